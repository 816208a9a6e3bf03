"""The intermediate representations of code generation, one module each, with its
printer (docs/codegen.md): `res` (the resolved program), `thr` (its threads), `sch` (their
schedules), `seq` (the sequential program) and `map` (its tasks on processors). The passes
(codegen/doc2res/, res2thr.py, thr2sch.py, sch2seq/, seq2map.py) import these, never
each other."""
