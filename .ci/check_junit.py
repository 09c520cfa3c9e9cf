#!/usr/bin/env python3
"""Checks a JUnit XML report of `dp check` against the elements and attributes the JUnit schema
(the Ant/Jenkins JUnit.xsd) requires, with Python's xml.etree as the consumer:

    python3 .ci/check_junit.py out/junit.xml [--tests N] [--failures N]

testsuites > testsuite (name, tests, failures, errors, time, timestamp, hostname, id, package;
properties, system-out, system-err) > testcase (name, classname, time; failure with message and
type). The counts must add up. Exits non-zero with the first problem.
"""

import argparse
import sys
import xml.etree.ElementTree as ET

SUITE_ATTRS = ["name", "tests", "failures", "errors", "time", "timestamp", "hostname", "id", "package"]
CASE_ATTRS = ["name", "classname", "time"]


def check(path, want_tests=None, want_failures=None):
    root = ET.parse(path).getroot()
    assert root.tag == "testsuites", f"root is <{root.tag}>, not <testsuites>"
    suites = root.findall("testsuite")
    assert suites, "no <testsuite>"
    total = failures = 0
    for s in suites:
        for a in SUITE_ATTRS:
            assert a in s.attrib, f"testsuite {s.get('name')!r} lacks the attribute {a}"
        float(s.get("time"))
        for child in ["properties", "system-out", "system-err"]:
            assert s.find(child) is not None, f"testsuite {s.get('name')!r} lacks <{child}>"
        cases = s.findall("testcase")
        assert len(cases) == int(s.get("tests")), f"testsuite {s.get('name')!r}: tests={s.get('tests')} but {len(cases)} testcases"
        failed = 0
        for c in cases:
            for a in CASE_ATTRS:
                assert a in c.attrib, f"testcase {c.get('name')!r} lacks the attribute {a}"
            assert float(c.get("time")) >= 0.0
            for f in c.findall("failure"):
                assert f.get("message") and f.get("type"), f"failure of {c.get('name')!r} lacks message or type"
                failed += 1
        assert failed == int(s.get("failures")), f"testsuite {s.get('name')!r}: failures={s.get('failures')} but {failed}"
        total += len(cases)
        failures += failed
    assert total == int(root.get("tests")), f"testsuites tests={root.get('tests')} but {total}"
    assert failures == int(root.get("failures")), f"testsuites failures={root.get('failures')} but {failures}"
    if want_tests is not None:
        assert total == want_tests, f"{total} testcases, expected {want_tests}"
    if want_failures is not None:
        assert failures == want_failures, f"{failures} failures, expected {want_failures}"
    return len(suites), total, failures


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report")
    ap.add_argument("--tests", type=int)
    ap.add_argument("--failures", type=int)
    a = ap.parse_args()
    try:
        suites, tests, failures = check(a.report, a.tests, a.failures)
    except (AssertionError, ET.ParseError, ValueError) as e:
        print(f"{a.report}: not a valid JUnit report: {e}", file=sys.stderr)
        return 1
    print(f"{a.report}: valid JUnit XML, {suites} testsuites, {tests} testcases, {failures} failures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
