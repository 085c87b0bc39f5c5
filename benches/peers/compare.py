"""Reads criterion's estimates for the propagation and training benches and the numpy and
PyTorch peers' timings, prints a side-by-side table with ratios and the batch
propagation's effective GFLOP/s, and writes benches/peers/last_run.json."""
import json
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
CRITERION = ROOT / "target" / "criterion"


def rust_us(group, name):
    path = CRITERION / group / name / "new" / "estimates.json"
    est = json.loads(path.read_text())
    return est["median"]["point_estimate"] / 1000.0


def batch_flops():
    """Multiply-adds of the diagonal batch-64 propagation, counted as 2 flops each."""
    b, sizes = 64, [16, 200, 200, 200, 4]
    macs = sum(2 * n_in * n_out for n_in, n_out in zip(sizes[:-2], sizes[1:-1]))  # W m and (W∘W) v
    macs += sizes[-1] * sizes[-2] * (1 + sizes[-1])  # output mean and W diag(v) Wᵀ
    return 2.0 * macs * b


def main():
    peer = json.loads(subprocess.check_output([sys.executable, str(ROOT / "benches/peers/propagate_numpy.py")]))
    rows = [
        ("diagonal mean+cov", "diagonal_mean_cov", "diagonal_mean_cov_us"),
        ("diagonal mean+cov+exact Jacobian", "diagonal_mean_cov_exact_jacobian", "diagonal_mean_cov_exact_jacobian_us"),
        ("diagonal batch of 64, mean+cov", "diagonal_batch64_mean_cov", "diagonal_batch64_mean_cov_us"),
    ]
    out = {"numpy": peer["numpy"], "rows": []}
    print(f"{'benchmark':38} {'nnddp µs':>12} {'numpy µs':>12} {'numpy/nnddp':>12}")
    for label, rust_name, peer_key in rows:
        r, p = rust_us("propagation", rust_name), peer[peer_key]
        print(f"{label:38} {r:12.1f} {p:12.1f} {p / r:12.2f}")
        out["rows"].append({"benchmark": label, "nnddp_us": r, "numpy_us": p, "ratio": p / r})
    for name in ["diagonal_mean_cov_paper_jacobian", "correlated_mean_cov_jacobian", "deterministic_forward"]:
        r = rust_us("propagation", name)
        print(f"{name:38} {r:12.1f}")
        out["rows"].append({"benchmark": name, "nnddp_us": r})
    torch_peer = json.loads(subprocess.check_output([sys.executable, str(ROOT / "benches/peers/train_torch.py")]))
    out["torch"] = torch_peer["torch"]
    print(f"{'training update, batch 10':38} {'nnddp µs':>12} {'torch µs':>12} {'torch/nnddp':>12}")
    for label, rust_name, peer_key in [
        ("AdaDelta", "train_50_updates_batch10_adadelta", "adadelta_update_us"),
        ("Adam", "train_50_updates_batch10_adam", "adam_update_us"),
    ]:
        r, p = rust_us("training", rust_name) / 50.0, torch_peer[peer_key]
        print(f"{label:38} {r:12.1f} {p:12.1f} {p / r:12.2f}")
        out["rows"].append({"benchmark": f"training update, batch 10, {label}", "nnddp_us": r, "torch_us": p, "ratio": p / r})
    refit = rust_us("training", "online_refit_40_samples")
    print(f"{'on-line re-fit, 40 samples (16 -> 4)':38} {refit:12.1f}")
    out["rows"].append({"benchmark": "on-line re-fit, 40 samples", "nnddp_us": refit})
    peak_s = rust_us("peak", "dgemm_512") * 1e-6
    peak = 2.0 * 512**3 / peak_s / 1e9
    batch = batch_flops() / (rust_us("propagation", "diagonal_batch64_mean_cov") * 1e-6) / 1e9
    print(f"practical peak (512³ dgemm, matrixmultiply): {peak:.1f} GFLOP/s")
    print(f"batch-64 propagation: {batch:.2f} GFLOP/s = {100 * batch / peak:.0f} % of peak")
    out.update({"peak_gflops": peak, "batch64_gflops": batch, "batch64_fraction_of_peak": batch / peak})
    (ROOT / "benches/peers/last_run.json").write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
