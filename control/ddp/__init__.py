"""Game-theoretic differential dynamic programming (report section 3.6, eqs. 135-159).

``problem`` describes a two-player game, ``derivatives`` expands it, ``discrete`` and
``continuous`` are the two solvers, ``riccati`` holds the closed-form linear-quadratic references,
and ``systems/`` the concrete problems (pendulum, quadrotor, TOML linear-quadratic game).
"""
