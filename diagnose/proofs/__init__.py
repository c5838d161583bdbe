"""flexarm.diagnose.proofs: the proofs of the diagnosis, apart from it. The generators
(`generate`, `generate_open`) conceal physics in synthetic recordings through the plant alone;
`prove`, `prove_open` and `prove_closed` run the diagnosis on them and score it; `prove_cmd` is
`flexarm prove`. Nothing of the diagnosis imports this package, and the generators import nothing
of the diagnosis (tests/diagnose/test_diagnose_layout.py checks both)."""
