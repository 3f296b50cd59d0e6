"""Emitters: write the functions of ``models.functions`` as self-contained C.

Two backends, one per module, share names and argument layouts: ``sympy_backend`` (SymPy CSE
and C printer) and ``casadi_backend`` (conversion to CasADi SX and CasADi's C generator).
``python -m codegen`` (``make codegen``) writes ``generated/``; see ``codegen.__main__``.
"""
