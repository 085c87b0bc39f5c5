"""Vectorised numpy peer of nnddp's diagonal moment propagation (the same math).

Network 16 -> 200x3 -> 4 (weights N(0, 1/fan_in), biases U[-1, 1]), input std 0.3.
Times, per call: mean+covariance; mean+covariance+exact Jacobian (reverse accumulation
through the variances, as nnddp); a batch of 64 inputs (mean+covariance).
Prints one JSON object with the median times in microseconds.
"""
import json
import sys
import timeit

import numpy as np
from scipy.special import erfcx, ndtr

SQRT_HALF_PI = np.sqrt(np.pi / 2.0)
INV_SQRT_2PI = 1.0 / np.sqrt(2.0 * np.pi)


def network(rng):
    sizes = [16, 200, 200, 200, 4]
    return [(rng.normal(0.0, 1.0 / np.sqrt(n_in), (n_out, n_in)), rng.uniform(-1.0, 1.0, n_out))
            for n_in, n_out in zip(sizes[:-1], sizes[1:])]


def moments(p, s):
    """Erelu, Vrelu and their derivatives (Mills-ratio form, as nnddp)."""
    sigma = np.sqrt(s)
    t = p / sigma
    u = np.abs(t)
    r = SQRT_HALF_PI * erfcx(u / np.sqrt(2.0))
    pdf = np.exp(-0.5 * u * u) * INV_SQRT_2PI
    g = 1.0 - u * r
    h = r - u * g
    pos = t >= 0.0
    q = pdf * r
    cdf = np.where(pos, 1.0 - q, q)
    m = np.where(pos, t + pdf * g, pdf * g)
    v = np.where(pos, 1.0 - pdf * (t * g + r) - (pdf * g) ** 2, pdf * (h - pdf * g * g))
    v = np.maximum(v, 0.0)
    mean, var = sigma * m, s * v
    dmean_ds = 0.5 * pdf / sigma
    dvar_dmu = 2.0 * mean * (1.0 - cdf)
    dvar_ds = v - t * m * (1.0 - cdf)
    return mean, var, cdf, dmean_ds, dvar_dmu, dvar_ds


def propagate(net, mu, var0, jacobian):
    (w1, b1), hidden, (wo, bo) = net[0], net[1:-1], net[-1]
    p, s = w1 @ mu + b1, (w1 * w1) @ var0
    trace = []
    layers = [(w1, b1)] + hidden
    for i in range(len(layers)):
        mean, var, *d = moments(p, s)
        trace.append(d)
        if i + 1 < len(layers):
            w, b = layers[i + 1]
            p, s = w @ mean + b, (w * w) @ var
    ey = wo @ mean + bo
    cov = (wo * var) @ wo.T
    if not jacobian:
        return ey, cov
    lam_mu, lam_v = wo.T.copy(), np.zeros((wo.shape[1], wo.shape[0]))
    for i in reversed(range(len(layers))):
        cdf, dmean_ds, dvar_dmu, dvar_ds = trace[i]
        lam_p = lam_mu * cdf[:, None] + lam_v * dvar_dmu[:, None]
        lam_s = lam_mu * dmean_ds[:, None] + lam_v * dvar_ds[:, None]
        w = layers[i][0]
        lam_mu = w.T @ lam_p
        if i > 0:
            lam_v = (w * w).T @ lam_s
    return ey, cov, lam_mu.T


def propagate_batch(net, means, variances):
    (w1, b1), hidden, (wo, bo) = net[0], net[1:-1], net[-1]
    p, s = w1 @ means + b1[:, None], (w1 * w1) @ variances
    layers = [(w1, b1)] + hidden
    for i in range(len(layers)):
        mean, var, *_ = moments(p, s)
        if i + 1 < len(layers):
            w, b = layers[i + 1]
            p, s = w @ mean + b[:, None], (w * w) @ var
    ey = wo @ mean + bo[:, None]
    covs = np.einsum("ik,kb,jk->bij", wo, var, wo)
    return ey, covs


def median_us(fn, number):
    runs = timeit.repeat(fn, number=number, repeat=15)
    return 1e6 * float(np.median(runs)) / number


def main():
    rng = np.random.default_rng(1)
    net = network(rng)
    mu = rng.uniform(-1.0, 1.0, 16)
    var0 = np.full(16, 0.09)
    means = rng.uniform(-1.0, 1.0, (16, 64))
    variances = np.full((16, 64), 0.09)
    # Self-check: the exact Jacobian against central finite differences of E[y].
    _, _, jac = propagate(net, mu, var0, True)
    fd = np.empty_like(jac)
    for c in range(16):
        e = np.zeros(16)
        e[c] = 1e-5
        fd[:, c] = (propagate(net, mu + e, var0, False)[0] - propagate(net, mu - e, var0, False)[0]) / 2e-5
    jac_error = float(np.abs(jac - fd).max() / np.abs(fd).max())
    assert jac_error < 1e-5, f"numpy peer Jacobian off by {jac_error}"
    result = {
        "numpy": np.__version__,
        "jacobian_vs_finite_differences": jac_error,
        "diagonal_mean_cov_us": median_us(lambda: propagate(net, mu, var0, False), 200),
        "diagonal_mean_cov_exact_jacobian_us": median_us(lambda: propagate(net, mu, var0, True), 200),
        "diagonal_batch64_mean_cov_us": median_us(lambda: propagate_batch(net, means, variances), 50),
    }
    json.dump(result, sys.stdout)
    print()


if __name__ == "__main__":
    main()
