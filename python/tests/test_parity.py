"""A model fitted in Python predicts the same numbers as the same model fitted in Rust from
the same data and seed, bit for bit: the reference comes from the library's own test
(`tests/nn/python_parity.rs`), run here with cargo on the same machine."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np

import nnddp

ROOT = Path(__file__).resolve().parents[2]


def rust_reference(tmp_path):
    out = tmp_path / "parity.json"
    env = dict(os.environ, NNDDP_PARITY_OUT=str(out))
    cmd = ["cargo", "test", "--release", "-p", "nnddp", "--test", "lib", "--", "--exact",
           "nn::python_parity::the_python_parity_reference_is_deterministic"]
    subprocess.run(cmd, cwd=ROOT, env=env, check=True, capture_output=True)
    return json.loads(out.read_text())


def test_python_fits_and_predicts_what_rust_does(tmp_path):
    ref = rust_reference(tmp_path)
    model = nnddp.NnModel(
        2, 2, hidden=ref["hidden"], seed=ref["seed"],
        params={"train": {"max_updates": ref["max_updates"]}},
    )
    model.add_samples(np.array(ref["x"]), np.array(ref["y"]))
    model.fit()
    for q, want in zip(ref["queries"], ref["predictions"]):
        mean, cov, jac = model.predict(np.array(q), np.eye(2) * ref["query_var"], jacobian=True)
        assert mean.tolist() == want["mean"]
        assert cov.tolist() == want["cov"]
        assert jac.tolist() == want["jacobian"]
