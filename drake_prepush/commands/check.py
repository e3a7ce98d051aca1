"""Re-verify a plan file against a trusted scenario.

The scenario that decides physics and success is the bundled file when the plan names a bundled
scenario (any difference of the plan's own copy is a failure); otherwise the plan's copy, validated
as strictly as a scenario file, and the report says it was trusted. Epsilon, the weights and the
theta and speed limits come from that scenario, never from the plan's own fields.

Checks the rollout of the stored segments against the stored states, that
every state keeps the pad on the object (exact polygon test) with the grasp
holding, that every executed twist is a stable push of its pusher at its
segment's start state (the motion cone and the exact membership check of
docs/mechanics.md), that every pusher name matches its index and every twist
is within the scenario's speed limit, and that the stored goal distance and
`reached` agree.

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
    if report.scenario:
        print(f"{args.plan}: {report.scenario}")
    if not args.quiet:
        for note in report.notes:
            print(f"note: {note}")
    for failure in report.failures:
        print(f"FAIL: {failure}")
    if not report.ok:
        print(f"{args.plan}: {len(report.failures)} check(s) failed")
        return 1
    verdict = goal_line(plan, distance=report.goal_distance, failures=0, epsilon=report.epsilon)
    print(f"{args.plan}: every check passes; {verdict}")
    return 0 if report.goal_distance <= report.epsilon else 1
