"""The seed's back-substitution (eqs. 1-13, 19-24, 39-62): accelerations from M and f by eliminating
each device's gimbal and wheel rows into the hub's, as the reference does. The model's
``accel_backsub`` and ``backsub_matrices`` Functions; the production ``accel`` uses
:func:`vscmg.model.eom.solve_accelerations`, and the verification checks the two agree.

The fault hook (:mod:`vscmg.model.faults`) reaches "bs.d_g[i]", "bs.d_O[i]" and "bs.den[i]".
"""

from __future__ import annotations

import casadi as cs

from .faults import Mutate, hook
from .layout import Layout


def back_substitution_system(M: cs.SX, f: cs.SX, layout: Layout, mutate: Mutate | None = None) -> tuple[cs.SX, dict[str, cs.SX]]:
    """Accelerations by the seed's back-substitution (eqs. 1-13, 19-24, 39-62).

    Per device the gimbal and wheel rows give
      gammaDDot = a_g.rDDot + b_g.omegaDot + c_g OmegaDot + d_g,
      OmegaDot  = a_O.rDDot + b_O.omegaDot + c_O gammaDDot + d_O,
    hence OmegaDot = p.rDDot + q.omegaDot + s with
      p = (a_O + c_O a_g) / (1 - c_O c_g), q = (b_O + c_O b_g) / (1 - c_O c_g),
      s = (c_O d_g + d_O) / (1 - c_O c_g).
    Substituted into the hub rows: [A B; C D] [rDDot; omegaDot] = [v_trans; v_rot] (a 6x6 solve).
    """
    r, w = layout.rDDot, layout.omegaDot
    A, B = M[r, r], M[r, w]
    C, D = M[w, r], M[w, w]
    vt, vr = f[r], f[w]
    coeffs = []
    for i in range(layout.n):
        ig, iw = layout.gimbal_row(i), layout.wheel_row(i)
        mg, mw = M[ig, ig], M[iw, iw]
        a_g, b_g = -M[ig, r].T / mg, -M[ig, w].T / mg
        c_g, d_g = -M[ig, iw] / mg, f[ig] / mg
        a_O, b_O = -M[iw, r].T / mw, -M[iw, w].T / mw
        c_O, d_O = -M[iw, ig] / mw, f[iw] / mw
        d_g, d_O = hook(mutate, f"bs.d_g[{i}]", d_g), hook(mutate, f"bs.d_O[{i}]", d_O)
        den = hook(mutate, f"bs.den[{i}]", 1 - c_O * c_g)
        p, q, s = (a_O + c_O * a_g) / den, (b_O + c_O * b_g) / den, (c_O * d_g + d_O) / den
        u_r, v_r = M[r, ig], M[r, iw]
        u_w, v_w = M[w, ig], M[w, iw]
        # A_contr, B_contr, C_contr, D_contr, v_trans,contr, v_rot,contr (seed eqs. 39-62)
        A += u_r @ a_g.T + (v_r + u_r * c_g) @ p.T
        B += u_r @ b_g.T + (v_r + u_r * c_g) @ q.T
        C += u_w @ a_g.T + (v_w + u_w * c_g) @ p.T
        D += u_w @ b_g.T + (v_w + u_w * c_g) @ q.T
        vt -= u_r * d_g + (v_r + u_r * c_g) * s
        vr -= u_w * d_g + (v_w + u_w * c_g) * s
        coeffs.append((a_g, b_g, c_g, d_g, p, q, s))
    # the seed eliminates rDDot first: omegaDot = [D - C A^-1 B]^-1 (v_rot - C A^-1 v_trans)
    Ainv = cs.inv(A)
    omegaDot = cs.solve(D - C @ Ainv @ B, vr - C @ Ainv @ vt)
    rDDot = Ainv @ (vt - B @ omegaDot)
    gdd, odd = [], []
    for (a_g, b_g, c_g, d_g, p, q, s) in coeffs:
        Od = cs.dot(p, rDDot) + cs.dot(q, omegaDot) + s
        gdd.append(cs.dot(a_g, rDDot) + cs.dot(b_g, omegaDot) + c_g * Od + d_g)
        odd.append(Od)
    mats = {"A": A, "B": B, "C": C, "D": D, "v_trans": vt, "v_rot": vr}
    return cs.vertcat(rDDot, omegaDot, *gdd, *odd), mats
