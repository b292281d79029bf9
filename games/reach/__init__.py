"""Level-set reachability pursuit in dynamic flows (report section 3.5, eqs. 121-134).

Small modules, one concept each: ``grid`` (the box and its nodes), ``upwind`` (one-sided
derivatives: first order, ENO2, WENO5), ``hamiltonian`` (the front Hamiltonian of eq. 126 and its
Godunov / Lax-Friedrichs numerical forms), ``solver`` (settings, TVD-RK3 with a CFL step),
``reinit`` (signed-distance reinitialisation), ``capture`` (time-to-capture by set inclusion,
Proposition 3 / Remark 2, and the modified eq. 128-129), ``paths`` (backtracking, eqs. 130-132) and
``scenario`` (the TOML problem file).
"""
