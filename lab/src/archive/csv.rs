//! The archive's CSV form (the parent module's docs give the layout).

use std::fmt::Write as _;
use std::path::Path;

use super::{
    ArchiveMeta, ArchivedCheck, ArchivedEpisode, ArchivedTrial, ArmArchive, MAX_ARCHIVE_BYTES,
};
use nnddp::fsio::{read_bounded, write_atomic};
use nnddp::{Error, Result};

impl ArmArchive {
    /// The archive as CSV text (module docs).
    ///
    /// # Errors
    /// The metadata cannot be written as JSON.
    pub fn to_csv(&self) -> Result<String> {
        let meta =
            serde_json::to_string(&self.meta).map_err(|e| Error::Serialization(e.to_string()))?;
        let mut text = format!("# {meta}\n{}\n", self.header().join(","));
        for t in &self.trials {
            for e in &t.episodes {
                let _ = write!(
                    text,
                    "{},{},{},{}",
                    t.number, e.episode, e.random as u8, e.total_reward
                );
                for v in &e.outcomes {
                    let _ = write!(text, ",{v}");
                }
                for c in &e.checks {
                    let _ = write!(text, ",{},{},{}", c.sse, c.inside, c.dims);
                }
                text.push('\n');
            }
        }
        Ok(text)
    }

    /// Writes the archive to `path`, atomically, creating its folder.
    ///
    /// # Errors
    /// I/O errors.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        if let Some(dir) = path.as_ref().parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        write_atomic(path, self.to_csv()?.as_bytes())
    }

    /// Reads an archive written by [`Self::write`] (at most [`MAX_ARCHIVE_BYTES`]).
    ///
    /// # Errors
    /// I/O errors, a file too large, and [`Error::Serialization`] naming the line of a
    /// malformed one (bad metadata, header or cell, rows out of order).
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = read_bounded(path, MAX_ARCHIVE_BYTES)?;
        Self::from_csv(&text).map_err(|e| match e {
            Error::Serialization(m) => Error::Serialization(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// Parses CSV text written by [`Self::to_csv`].
    ///
    /// # Errors
    /// [`Error::Serialization`] naming the line of the first problem (`line 4: …`).
    pub fn from_csv(text: &str) -> Result<Self> {
        Self::parse(text).map_err(Error::Serialization)
    }

    fn parse(text: &str) -> std::result::Result<Self, String> {
        let mut lines = text.lines();
        let meta: ArchiveMeta = lines
            .next()
            .and_then(|l| l.strip_prefix("# "))
            .ok_or("line 1: not `# ` and the arm's metadata")
            .and_then(|m| serde_json::from_str(m).map_err(|_| "line 1: malformed metadata"))?;
        let header: Vec<&str> = lines
            .next()
            .ok_or("line 2: no header")?
            .split(',')
            .collect();
        let (outcomes, processes) = parse_header(&header)?;
        let mut archive = ArmArchive {
            meta,
            outcomes,
            processes,
            trials: Vec::new(),
        };
        for (i, line) in lines.enumerate() {
            let at = i + 3;
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != header.len() {
                return Err(format!(
                    "line {at}: {} cells, the header has {}",
                    cells.len(),
                    header.len()
                ));
            }
            let (number, episode) =
                parse_row(&archive, &cells).map_err(|e| format!("line {at}: {e}"))?;
            archive
                .push(number, episode)
                .map_err(|e| format!("line {at}: {e}"))?;
        }
        if archive.trials.is_empty() {
            return Err("no episodes".into());
        }
        Ok(archive)
    }

    fn header(&self) -> Vec<String> {
        let mut h: Vec<String> = ["trial", "episode", "random", "return"]
            .map(String::from)
            .to_vec();
        h.extend(self.outcomes.iter().cloned());
        for n in 0..self.processes {
            h.extend(["sse", "inside", "dims"].map(|c| format!("p{n}_{c}")));
        }
        h
    }

    /// Appends an episode read from a row: to the last trial, or as a new trial's first.
    fn push(&mut self, number: usize, episode: ArchivedEpisode) -> std::result::Result<(), String> {
        match self.trials.last_mut() {
            Some(t) if t.number == number => {
                if episode.episode != t.episodes.len() {
                    return Err(format!(
                        "trial {number}: episode {} after {}",
                        episode.episode,
                        t.episodes.len()
                    ));
                }
                t.episodes.push(episode);
            }
            last => {
                if last.is_some_and(|t| t.number >= number) || episode.episode != 0 {
                    return Err(format!(
                        "trial {number} episode {} out of order",
                        episode.episode
                    ));
                }
                self.trials.push(ArchivedTrial {
                    number,
                    episodes: vec![episode],
                });
            }
        }
        Ok(())
    }
}

fn parse_header(header: &[&str]) -> std::result::Result<(Vec<String>, usize), String> {
    if header.len() < 4 || header[..4] != ["trial", "episode", "random", "return"] {
        return Err("line 2: the header does not start with trial,episode,random,return".into());
    }
    let first_check = header
        .iter()
        .position(|h| *h == "p0_sse")
        .unwrap_or(header.len());
    let outcomes: Vec<String> = header[4..first_check]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let checks = &header[first_check..];
    if !checks.len().is_multiple_of(3) {
        return Err("line 2: the check columns are not triples".into());
    }
    let processes = checks.len() / 3;
    for n in 0..processes {
        let want = ["sse", "inside", "dims"].map(|c| format!("p{n}_{c}"));
        if checks[3 * n..3 * n + 3] != want {
            return Err(format!("line 2: expected {want:?} for process {n}"));
        }
    }
    Ok((outcomes, processes))
}

fn parse_row(
    a: &ArmArchive,
    cells: &[&str],
) -> std::result::Result<(usize, ArchivedEpisode), String> {
    let int = |s: &str| {
        s.parse::<usize>()
            .map_err(|_| format!("`{s}` is not a count"))
    };
    let num = |s: &str| {
        s.parse::<f64>()
            .map_err(|_| format!("`{s}` is not a number"))
    };
    let random = match cells[2] {
        "0" => false,
        "1" => true,
        other => return Err(format!("random is `{other}`, not 0 or 1")),
    };
    let total_reward = num(cells[3])?;
    if !total_reward.is_finite() {
        return Err("the return is not finite".into());
    }
    let k = 4 + a.outcomes.len();
    let outcomes = cells[4..k]
        .iter()
        .map(|c| num(c))
        .collect::<std::result::Result<_, _>>()?;
    let checks = cells[k..]
        .chunks(3)
        .map(|c| {
            let check = ArchivedCheck {
                sse: num(c[0])?,
                inside: int(c[1])?,
                dims: int(c[2])?,
            };
            if check.inside > check.dims || !(check.sse >= 0.0 && check.sse.is_finite()) {
                return Err(format!("an inconsistent check {c:?}"));
            }
            Ok(check)
        })
        .collect::<std::result::Result<_, String>>()?;
    let episode = ArchivedEpisode {
        episode: int(cells[1])?,
        random,
        total_reward,
        outcomes,
        checks,
    };
    Ok((int(cells[0])?, episode))
}
