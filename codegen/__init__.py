"""Emitters: write the functions of ``models.functions`` as self-contained C.

Two emitters, one per module, share names and argument layouts: ``sympy_emitter`` (SymPy CSE
and C printer) and ``casadi_emitter`` (conversion to CasADi SX and CasADi's C generator). Each
turns a function into a straight-line ``program.Program`` for its batch vectorised across states
(``program``); the SymPy emitter writes its one-state function from the same program, with the
vectorisable sine and cosine of ``trig``. ``common`` holds the prototypes and the plants' RK4
loops. ``python -m codegen`` (``make codegen``) writes ``generated/``; see ``codegen.__main__``.
"""
