"""The image fit's leave-block-out sandwich (`_image_fit_result._with_block_sandwich`).

Known answer: the covariance from the cluster-robust sandwich written plainly, block by
block (the jackknife's residuals (I - H_bb)^-1 r_b, the scores, the CR3 scale, the larger
of the two covariances in every direction), on seeded random residuals and Jacobian with
blocks of several sizes (two views of 400 and 230 samples, 41 a block, each view's nodes
and tip a block of their own, a clamp prior of 5 rows).
"""

from types import SimpleNamespace

import numpy as np

from rodload.vision._image_fit_result import BLOCK_SAMPLES, _with_block_sandwich


def _plain(blocks, prior, rw, Jw, cov_x):
    n_blocks = len(blocks)
    scores = []
    for rows in blocks:
        jb = Jw[rows]
        rb = np.linalg.solve(np.eye(len(rows)) - jb @ cov_x @ jb.T, rw[rows])
        scores.append(jb.T @ rb)
    scores = np.array(scores)
    meat = scores.T @ scores * ((n_blocks - 1) / n_blocks) + Jw[prior].T @ Jw[prior]
    sandwich = cov_x @ meat @ cov_x
    vals, vecs = np.linalg.eigh(cov_x)
    half = vecs * np.sqrt(vals)
    inv_half = vecs / np.sqrt(vals)
    ratio_vals, ratio_vecs = np.linalg.eigh(inv_half.T @ sandwich @ inv_half)
    return half @ ((ratio_vecs * np.maximum(ratio_vals, 1.0)) @ ratio_vecs.T) @ half.T


def test_the_blocks_stacked_by_size_give_the_plain_block_by_block_sandwich():
    rng = np.random.default_rng(17)
    n_nodes, k = 30, 11
    views, geometry, blocks, start = [], [], [], 0
    for n_samples in (400, 230):
        views.append(SimpleNamespace(q=np.zeros((n_samples, 2)), n_rows=n_samples + 1))
        feet = rng.uniform(0.0, n_nodes, n_samples)  # where each sample's foot is
        geometry.append({"seg": np.floor(feet), "alpha": feet % 1.0, "m": float(n_nodes)})
        order = np.argsort(feet / n_nodes, kind="stable")
        blocks += [start + order[b:b + BLOCK_SAMPLES]
                   for b in range(0, n_samples, BLOCK_SAMPLES)]
        blocks.append(np.arange(start + n_samples, start + n_samples + 1 + n_nodes + 1))
        start += n_samples + 1 + n_nodes + 1
    n_rows = start + 5
    pb = SimpleNamespace(views=views, s_nodes=np.zeros(n_nodes + 1))
    Jw = rng.normal(size=(n_rows, k))
    rw = rng.normal(size=n_rows) * np.linspace(0.5, 2.0, n_rows)  # uneven: widens
    cov_x = np.linalg.inv(Jw.T @ Jw)
    got = _with_block_sandwich(pb, geometry, rw, Jw, cov_x)
    want = _plain(blocks, np.arange(start, n_rows), rw, Jw, cov_x)
    assert sorted({len(b) for b in blocks}) == [25, 31, 32, 41]  # four sizes stacked
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)  # rounding only
    assert not np.allclose(got, cov_x, rtol=1e-3)  # the sandwich widened some direction
