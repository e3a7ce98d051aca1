"""The entropy-relaxed NLP of the paper (Eq. 9-14) and the pipeline that turns its solution into a plan.

`program` builds the MathematicalProgram (shared with the exact MINLP, which adds binaries); `relax`
solves it with SNOPT or IPOPT, rounds the pusher probabilities (Eq. 10) and polishes the rounding.
"""
