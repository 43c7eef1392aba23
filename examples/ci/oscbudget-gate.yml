# A GitHub Actions job that runs an error budget and fails the build when it breaks its limits.
# Copy to .github/workflows/ in the repository that holds your profiles.
#
# oscbudget's exit codes: 0 every limit passes, 1 a limit fails (or, with --baseline, a
# significant regression beyond the tolerance), 3 inconclusive (too few samples to decide at
# the limit's confidence: the log says how many would), 2 bad input.
name: error budget
on: [push, pull_request]

jobs:
  budget:
    runs-on: ubuntu-latest
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with: {python-version: "3.11"}
      - run: pip install "oscbudget @ git+https://github.com/OWNER/oscbudget"   # or from your index

      # the baseline: the last results of the main branch, if a previous run stored them
      - uses: actions/cache/restore@v4
        with:
          path: baseline
          key: budget-main-${{ github.run_id }}
          restore-keys: budget-main-

      # run the budget, gate it (limits from the profile), JUnit for the test report; the
      # Markdown table goes into the job summary by itself (GITHUB_STEP_SUMMARY)
      - run: oscbudget run profiles/transport-aided.yaml -o results --samples 4000 --gate --junit gate.xml

      # against the baseline: fail only on a significant regression beyond 5 %
      - if: hashFiles('baseline/summary.json') != ''
        run: oscbudget gate results --baseline baseline --tolerance 5% --junit regression.xml

      - if: always()
        uses: actions/upload-artifact@v4
        with:
          name: error-budget
          path: |
            results/
            *.xml

      # on main, keep these results as the next baseline
      - if: github.ref == 'refs/heads/main'
        run: rm -rf baseline && cp -r results baseline
      - if: github.ref == 'refs/heads/main'
        uses: actions/cache/save@v4
        with:
          path: baseline
          key: budget-main-${{ github.run_id }}
