"""Code generation targets: each a printer (the math) and a templates folder (the structure)."""
