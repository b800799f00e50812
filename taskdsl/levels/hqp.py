"""The ``hqp`` strategy: Kanoun, Lamiraux & Wieber's prioritized sequence of QPs.

Kanoun et al. (IEEE T-RO 2011, Sec. V, Algorithm 1) solve one QP per priority level k,
regularized as in their eq. (49):

.. math::

    x_k^* = \\arg\\min_{x \\in S_k} \\tfrac12 \\|A_k x - b_k\\|^2 + \\tfrac12 \\|w\\|^2
            + \\tfrac12 \\rho \\|x\\|^2
    \\quad \\text{s.t. } C_k x - w \\le d_k,\\; w \\ge 0,

with :math:`S_0` the joint safety bounds. Proposition 4.1 describes the optimal set exactly,
so the next admissible set :math:`S_{k+1}` is :math:`S_k` plus, for every row of level k,

* an inequality satisfied at :math:`x_k^*` stays the inequality :math:`c^j x \\le d^j`;
* an inequality violated at :math:`x_k^*` becomes the equality :math:`c^j x = c^j x_k^*`;
* an equality row becomes :math:`a^j x = a^j x_k^*` (the achieved value, not the target).

In taskdsl every row r carries velocity bounds
:math:`\\dot\\sigma_{m,r} \\le A_r \\dot q_v \\le \\dot\\sigma_{M,r}` (equal for equality
tasks), so one slack form covers eqs. (45)-(48): the violation
:math:`s_r = A_r \\dot q - \\mathrm{clip}(A_r \\dot q, \\dot\\sigma_{m,r}, \\dot\\sigma_{M,r})`
is the residual of an equality row and the (two-sided) :math:`w` of an inequality row.
The level QP is therefore the cascade's; what differs is the set passed down: the cascade
keeps a violated range as the shifted band :math:`[\\dot\\sigma_m + s, \\dot\\sigma_M + s]`,
HQP fixes it at the achieved value, which is the exact optimal set of the unregularized
level (Prop. 4.1) and leaves lower levels no freedom along that row.

The generated C is ``codegen/templates/hqp.c.j2``; the Python reference is
:mod:`taskdsl.runtime.reference_hqp`.
"""

from __future__ import annotations

from taskdsl.levels.strategy import Strategy

#: HQP expresses every task type and inequality tasks at any level; it has no parameters
#: beyond the common ones. Only ``ghc`` reads a spec's ``priorities:`` section; HQP solves
#: the static hierarchy of the tasks' ``priority`` numbers.
HQP = Strategy("hqp", "hqp.c.j2")
