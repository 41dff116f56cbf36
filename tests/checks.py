"""What the Python test programs share: a check that prints and counts, and
the exit that reports them."""

FAILURES = []


def check(condition, what):
    print(("ok:   " if condition else "FAIL: ") + what, flush=True)
    if not condition:
        FAILURES.append(what)


def exit_code():
    """1 and the count if any check failed, else 0."""
    if FAILURES:
        print(f"{len(FAILURES)} check(s) failed")
        return 1
    print("all checks held")
    return 0
