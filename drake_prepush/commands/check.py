"""Re-verify a plan file from its contents alone.

Checks the rollout of the stored segments against the stored states, that
every state keeps the pad on the object (exact polygon test) with the grasp
holding, that every executed twist is a stable push of its pusher at its
segment's start state (the motion cone and the exact membership check of
mechanics.md 2.6), and that the stored goal distance and `reached` agree.

Example:
  prepush check plan.json

Exit codes: 0 every check passes and the plan reaches its goal (goal
distance <= epsilon); 1 some check fails (each failure is printed), or the
plan is valid but does not reach its goal; 2 the file cannot be read or is
not a plan.
"""

from __future__ import annotations


def add_arguments(parser) -> None:
    parser.add_argument("plan", metavar="PLAN.json", help="plan file written by prepush plan")
    parser.add_argument("--quiet", action="store_true", help="print only failures and the verdict")


def run(args) -> int:
    from drake_prepush.commands.outcome import goal_line, pushers_line, solver_line
    from drake_prepush.plan import check_plan, load_plan

    plan = load_plan(args.plan)
    report = check_plan(plan)
    if not args.quiet:
        print(f"{args.plan}: {pushers_line(plan)}")
        print(f"{args.plan}: {solver_line(plan)}")
        for note in report.notes:
            print(f"note: {note}")
    for failure in report.failures:
        print(f"FAIL: {failure}")
    if not report.ok:
        print(f"{args.plan}: {len(report.failures)} check(s) failed")
        return 1
    verdict = goal_line(plan, distance=report.goal_distance, failures=0)
    print(f"{args.plan}: every check passes; {verdict}")
    return 0 if report.goal_distance <= plan["epsilon"] else 1
