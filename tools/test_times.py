"""The times of the last `make test`: setup, each suite, the slowest tests (from the JUnit
files and time stamps make test leaves in build/test-results/).

    python3 tools/test_times.py [--results build/test-results] [--readme README.md]

With --readme, README's <!-- test-times --> block is rewritten from them."""
import argparse
import datetime
import os
import re
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SUITES = {"py311": "bpy 4.5 / Python 3.11", "py313": "bpy 5.3 / Python 3.13"}


def minutes(seconds):
    return f"{int(seconds // 60)}:{int(round(seconds % 60)):02d}"


def read(results):
    suites = {}
    for env in SUITES:
        path = os.path.join(results, f"{env}.xml")
        if not os.path.exists(path):
            continue
        root = ET.parse(path).getroot()
        suite = root if root.tag == "testsuite" else root.find("testsuite")
        cases = [(float(c.get("time", 0)), f"{c.get('classname', '').split('.')[-1]}::{c.get('name')}")
                 for c in suite.iter("testcase")]
        start = datetime.datetime.fromisoformat(suite.get("timestamp")).timestamp()
        suites[env] = {"tests": int(suite.get("tests")), "failures": int(suite.get("failures")) + int(suite.get("errors")),
                       "skipped": int(suite.get("skipped")), "seconds": float(suite.get("time")), "start": start,
                       "slowest": sorted(cases, reverse=True)[:3]}
    stamps = {}
    for name in ("started", "finished"):
        path = os.path.join(results, name)
        if os.path.exists(path):
            stamps[name] = float(open(path).read().strip())
    return suites, stamps


def summary(suites, stamps, note=""):
    if not suites:
        return "(no test results yet: run `make test`)"
    parts = []
    if "started" in stamps and "finished" in stamps:
        first = min(s["start"] for s in suites.values())
        parts.append(f"`make test` took {minutes(stamps['finished'] - stamps['started'])} in all, setup (both "
                     f"environments, the solver for four platforms) {minutes(max(first - stamps['started'], 0))}")
    for env, s in suites.items():
        slow = ", ".join(f"{name} {t:.0f} s" for t, name in s["slowest"])
        parts.append(f"the {SUITES[env]} suite {minutes(s['seconds'])} ({s['tests']} tests, {s['failures']} failed, "
                     f"{s['skipped']} skipped; slowest: {slow})")
    return ("Test times of the last clean-clone run on this 2-core machine (pip's download cache warm, "
            "nothing else built): " + "; ".join(parts) + "." + (f" {note}" if note else "") +
            " From `build/test-results/` (`make test`; `python3 tools/test_times.py --readme README.md`).")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=os.path.join(ROOT, "build", "test-results"))
    ap.add_argument("--readme")
    ap.add_argument("--note", default="", help="a remark on the run (what else the machine was doing)")
    args = ap.parse_args()
    text = summary(*read(args.results), note=args.note)
    print(text)
    if args.readme:
        readme = open(args.readme).read()
        block = re.compile(r"(<!-- test-times -->\n).*?(\n<!-- /test-times -->)", re.S)
        if not block.search(readme):
            raise SystemExit(f"{args.readme} has no <!-- test-times --> block")
        open(args.readme, "w").write(block.sub(lambda m: m.group(1) + text + m.group(2), readme))


if __name__ == "__main__":
    main()
