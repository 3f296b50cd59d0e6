"""Emitters: write the functions of ``models.functions`` as self-contained C.

Two emitters, one per module, share names and argument layouts: ``sympy_emitter`` (SymPy CSE
and C printer) and ``casadi_emitter`` (conversion to CasADi SX and CasADi's C generator).
``python -m codegen`` (``make codegen``) writes ``generated/``; see ``codegen.__main__``.
"""
