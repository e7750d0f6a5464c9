# A rehearsal campaign on GitHub Actions: four shards in a matrix, then one merge job.
# GitHub exports no shard index, so the matrix passes it: --shard N/4. Each shard uploads its
# output even when a case failed; the merge job joins them, says which cases are missing or
# duplicated, publishes junit.xml and index.html, and its exit code is the campaign's
# (0 PASS, 1 FAILED, 4 INCONCLUSIVE: README "Campaigns").
name: rehearsal campaign
on:
  workflow_dispatch:
    inputs:
      campaign:
        description: "campaign file"
        default: config/campaigns/estop-sweep.toml
        required: true
permissions:
  contents: read
jobs:
  shard:
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        shard: [1, 2, 3, 4]
    steps:
      - uses: actions/checkout@v5
      - name: build
        run: cargo build --release --locked
      - name: run shard ${{ matrix.shard }} of 4
        env:
          CAMPAIGN: ${{ inputs.campaign }}
          SHARD: ${{ matrix.shard }}
        run: target/release/hoistsim scenario "$CAMPAIGN" --shard "$SHARD/4" --retries 2 --out "shard-$SHARD"
      - uses: actions/upload-artifact@v6
        if: always()
        with:
          name: shard-${{ matrix.shard }}
          path: shard-${{ matrix.shard }}
  merge:
    needs: shard
    if: always()
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v5
      - name: build
        run: cargo build --release --locked
      - uses: actions/download-artifact@v7
        with:
          pattern: shard-*
          path: shards
      - name: merge
        run: target/release/hoistsim campaign merge --out merged shards/shard-*
      - uses: actions/upload-artifact@v6
        if: always()
        with:
          name: campaign-report
          path: merged
