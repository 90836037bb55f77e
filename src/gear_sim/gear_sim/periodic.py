"""Exact periodic steady state of fixed-step RK4 on x' = A(t) x + b(t) (model.md section 4.6).

The classical RK4 step (h = T_rev/S, S = 7200) of the linear system
x' = A(t) x + b(t) is affine: x_{n+1} = P_n x_n + q_n. With A(t) = A0 + K_m(t) A1
(A1 is the mesh-stiffness part, and A1 @ A1 = 0) and b(t) = b0 + beta(t) bv
(beta = K_m e + C_m e'), P_n and q_n are polynomials in the K_m values at t_n, t_n + h/2,
t_n + h and in beta. :func:`rk4_affine_maps` assembles them for all n at once as one
matrix product (S x n_words) @ (n_words x 100) of coefficient arrays and fixed matrix words.
:func:`periodic_states` finds the periodic state x_0 = Phi x_0 + Q (Phi: monodromy) by a
blocked scan (about sqrt(S) sequential batched 10x10 products) and the states of all S
steps by a batched forward sweep. The result is the exact fixed point of RK4 time stepping
with the same h.

Pure numpy.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["periodic_states", "rk4_affine_maps"]

# An operator expression is a dict: word -> coefficient (scalar or array over steps).
# A word is a tuple of letters 0 (A0) and 1 (A1), leftmost factor first; vector words end
# with the terminal "b0" or "bv".


def _lmul(expr: dict, kx: np.ndarray, zero_after_a1: frozenset = frozenset()) -> dict:
    """Left-multiply an expression by A_x = A0 + k_x A1.

    Words whose first factor w satisfies A1 @ w = 0 (listed in ``zero_after_a1`` as the
    first letter, 1 for A1 itself or a vector terminal) get no A1 term.
    """
    out: dict = {}
    for word, c in expr.items():
        terms = [(0, c)]
        if not (word and word[0] in zero_after_a1):
            terms.append((1, c * kx))
        for letter, coef in terms:
            key = (letter, *word)
            out[key] = out[key] + coef if key in out else coef
    return out


def _add(*terms: tuple[float, dict]) -> dict:
    out: dict = {}
    for scale, expr in terms:
        for word, c in expr.items():
            out[word] = out[word] + scale * c if word in out else scale * c
    return out


def _word_value(word: tuple, mats: tuple[np.ndarray, np.ndarray], vecs: dict) -> np.ndarray:
    if word and isinstance(word[-1], str):
        val = vecs[word[-1]]
        letters = word[:-1]
    else:
        val = np.eye(mats[0].shape[0])
        letters = word
    for letter in reversed(letters):
        val = mats[letter] @ val
    return val


def rk4_affine_maps(
    a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, bv: np.ndarray,
    k_a: np.ndarray, k_b: np.ndarray, k_c: np.ndarray,
    f_a: np.ndarray, f_b: np.ndarray, f_c: np.ndarray, h: float,
) -> tuple[np.ndarray, np.ndarray]:
    """P_n, q_n of x_{n+1} = P_n x_n + q_n for classical RK4 on x' = A(t) x + b(t).

    A(t) = A0 + k(t) A1 and b(t) = b0 + f(t) bv; suffixes a, b, c denote t_n, t_n + h/2,
    t_n + h. Expanded:
    P = I + h/6 (A_a + 4 A_b + A_c) + h^2/6 (A_b A_a + A_b^2 + A_c A_b)
        + h^3/12 (A_b^2 A_a + A_c A_b^2) + h^4/24 A_c A_b^2 A_a,
    q = h/6 [b_a + 4 b_b + b_c + h (A_b b_a + A_b b_b + A_c b_b)
        + h^2/2 (A_b^2 b_a + A_c A_b b_b) + h^3/4 A_c A_b^2 b_a].
    """
    n_steps = k_a.shape[0]
    zero = frozenset(
        name for name, val in ((1, a1 @ a1), ("b0", a1 @ b0), ("bv", a1 @ bv))
        if not np.any(val))

    def lmul(expr: dict, kx: np.ndarray) -> dict:
        return _lmul(expr, kx, zero)

    one = {(): 1.0}
    aa, ab, ac = lmul(one, k_a), lmul(one, k_b), lmul(one, k_c)
    ba, bb = lmul(aa, k_b), lmul(ab, k_b)
    cb = lmul(ab, k_c)
    bba, cbb = lmul(ba, k_b), lmul(bb, k_c)
    cbba = lmul(bba, k_c)
    p_expr = _add((h / 6, aa), (4 * h / 6, ab), (h / 6, ac),
                  (h**2 / 6, ba), (h**2 / 6, bb), (h**2 / 6, cb),
                  (h**3 / 12, bba), (h**3 / 12, cbb), (h**4 / 24, cbba))

    def vec(fx: np.ndarray) -> dict:
        return {("b0",): 1.0, ("bv",): fx}

    va, vb, vc = vec(f_a), vec(f_b), vec(f_c)
    b_va, b_vb = lmul(va, k_b), lmul(vb, k_b)
    c_vb = lmul(vb, k_c)
    bb_va = lmul(b_va, k_b)
    cb_vb = lmul(b_vb, k_c)
    cbb_va = lmul(bb_va, k_c)
    q_expr = _add((h / 6, va), (4 * h / 6, vb), (h / 6, vc),
                  (h**2 / 6, b_va), (h**2 / 6, b_vb), (h**2 / 6, c_vb),
                  (h**3 / 12, bb_va), (h**3 / 12, cb_vb), (h**4 / 24, cbb_va))

    mats = (a0, a1)
    vecs = {"b0": b0, "bv": bv}
    n = a0.shape[0]

    def assemble(expr: dict, size: int) -> np.ndarray:
        words, coefs = [], []
        for word, c in expr.items():
            val = _word_value(word, mats, vecs)
            if not np.any(val):
                continue  # e.g. A1 A1 = 0, A1 b0 = 0
            words.append(val.ravel())
            coefs.append(np.broadcast_to(np.asarray(c, dtype=float), (n_steps,)))
        return np.stack(coefs, axis=1) @ np.stack(words, axis=0)

    p_flat = assemble(p_expr, n * n)
    p_flat += np.eye(n).ravel()
    q = assemble(q_expr, n)
    return p_flat.reshape(n_steps, n, n), q


def _block_length(n_steps: int) -> int:
    """Divisor of n_steps closest to sqrt(n_steps)."""
    root = math.sqrt(n_steps)
    divisors = [d for d in range(1, int(root) + 2) if n_steps % d == 0]
    best = min(divisors, key=lambda d: abs(d - root))
    other = n_steps // best
    return best if abs(best - root) <= abs(other - root) else other


def periodic_states(p_maps: np.ndarray, q_maps: np.ndarray) -> np.ndarray:
    """States x_0..x_{S-1} of the S-periodic solution of x_{n+1} = P_n x_n + q_n.

    Blocked scan: block maps by L batched compositions, monodromy and block-start states
    by S/L sequential 10x10 steps, then a batched forward sweep inside the blocks.
    """
    n_steps, n, _ = p_maps.shape
    blk = _block_length(n_steps)
    nb = n_steps // blk
    pb = p_maps.reshape(nb, blk, n, n)
    qb = q_maps.reshape(nb, blk, n, 1)
    phi = pb[:, 0].copy()
    off = qb[:, 0].copy()
    for j in range(1, blk):
        off = pb[:, j] @ off + qb[:, j]
        phi = pb[:, j] @ phi
    mono = np.eye(n)
    total = np.zeros((n, 1))
    for b in range(nb):
        mono = phi[b] @ mono
        total = phi[b] @ total + off[b]
    lhs = np.eye(n) - mono
    if np.linalg.cond(lhs) > 1e13:
        raise ValueError("no unique periodic steady state: the monodromy matrix has an "
                         "eigenvalue at 1 (undamped resonance); add damping")
    x0 = np.linalg.solve(lhs, total)
    starts = np.empty((nb, n, 1))
    x = x0
    for b in range(nb):
        starts[b] = x
        x = phi[b] @ x + off[b]
    states = np.empty((nb, blk, n))
    x = starts
    for j in range(blk):
        states[:, j] = x[:, :, 0]
        if j + 1 < blk:
            x = pb[:, j] @ x + qb[:, j]
    return states.reshape(n_steps, n)
