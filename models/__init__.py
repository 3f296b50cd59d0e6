"""Symbolic models of Husky (SymPy): the single source of every generated equation.

`hrom` holds the Husky reduced-order model (paper eqs. 1-9), `vlip` the variable-length
inverted pendulum on a slope (eqs. 10-13), `parameters` the symbolic parameter vector read from
`src/wair/data/husky.toml`, and `functions` the list of functions that `codegen` emits.
"""
