//! An [`Ensemble`] read from a file is checked as [`Ensemble::new`] checks a new one: at
//! least [`MIN_MEMBERS`] members, all of the first one's dimensions.

use serde::Deserialize;

use super::{Bootstrap, Ensemble, MIN_MEMBERS};
use crate::error::{Error, check_dim};
use crate::model::ProcessModel;

/// The fields of a saved ensemble, before they are checked.
#[derive(Deserialize)]
pub(super) struct EnsembleRepr<M> {
    members: Vec<M>,
    bootstrap: Bootstrap,
    seed: u64,
    samples: usize,
}

impl<M: ProcessModel> TryFrom<EnsembleRepr<M>> for Ensemble<M> {
    type Error = Error;

    fn try_from(r: EnsembleRepr<M>) -> Result<Self, Error> {
        let first = r.members.first().filter(|_| r.members.len() >= MIN_MEMBERS);
        let Some(first) = first else {
            return Err(Error::Serialization(format!(
                "ensemble: {} members, at least {MIN_MEMBERS} needed",
                r.members.len()
            )));
        };
        let (dx, dy) = (first.input_dim(), first.output_dim());
        for (k, m) in r.members.iter().enumerate() {
            check_dim(&format!("ensemble member {k} input"), dx, m.input_dim())?;
            check_dim(&format!("ensemble member {k} output"), dy, m.output_dim())?;
        }
        Ok(Ensemble {
            members: r.members,
            bootstrap: r.bootstrap,
            seed: r.seed,
            samples: r.samples,
        })
    }
}
