"""The exact mixed-integer program (Eq. 6-8): the MINLP itself (`exact`), a generic best-first
branch-and-bound over Drake programs (`branch_and_bound`) and a translation to SCIP for a global bound
(`scip`, optional: `pip install '.[exact]'`)."""
