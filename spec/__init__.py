"""The shared spec pages (arm-file.md, recording.md, conventions.md, diagnosis.md), shipped as
`flexarm.spec` so that the links of generated headers and of runtime/c (`../../spec/...`) resolve
in a clone (spec/ at its root) and in an install (flexarm/spec/). Copies: tests/test_data_copies.py
keeps them byte-identical to the shared originals where those sit beside the clone."""
