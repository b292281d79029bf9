"""Stochastic differential games by forward-backward SDEs and least-squares Monte Carlo
(report section 3.7, eqs. 163-192): ``game`` (dynamics, Isaacs Hamiltonian, driver, feedback),
``sde`` (Euler-Maruyama), ``bases`` (regression bases), ``lsmc`` (the backward regression),
``riccati`` (scalar closed forms) and ``examples`` (the report's linear and nonlinear systems).
"""
