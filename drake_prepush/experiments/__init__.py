"""The evaluation: `common` (seeded instances, holding starts, a parallel map, the CSV writer and the
report files), one module per experiment (budget, variables, switching, exact, scaling, simulation:
each `run_NAME`, `table_from_csv`, `report`), and `compare`, the relaxation against the exact program
behind `prepush compare` and the exact experiment. `prepush experiment NAME` runs them."""
