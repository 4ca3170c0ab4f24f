# Regression scenarios spread over 4 runners, merged into one table, exit code and JUnit report.
# Copy to .github/workflows/regress.yml.
name: regress
on: [push, pull_request]
jobs:
  shard:
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        shard: [1, 2, 3, 4]
    steps:
      - uses: actions/checkout@v4
      - run: cargo build --release --locked
      # A failing scenario is the merge's verdict, not this job's: exit 1 (failures) passes, 2 (an error) fails.
      - run: |
          ./target/release/kitchen-sim regress tests/scenarios --shard ${{ matrix.shard }}/4 \
            --jsonl shard-${{ matrix.shard }}.jsonl || [ $? -eq 1 ]
      - uses: actions/upload-artifact@v4
        with:
          name: shard-${{ matrix.shard }}
          path: shard-${{ matrix.shard }}.jsonl
  merge:
    needs: shard
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/download-artifact@v4
        with:
          pattern: shard-*
          merge-multiple: true
      - run: cargo build --release --locked
      - run: ./target/release/kitchen-sim regress merge shard-*.jsonl --junit regress.xml
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: junit
          path: regress.xml
