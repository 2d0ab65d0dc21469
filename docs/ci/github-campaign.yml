# GitHub Actions: one encounter campaign spread over a matrix of machines, merged
# into one set of statistics, one JUnit file, one index.html and one SHA256SUMS.
#
# Copy to .github/workflows/campaign.yml. Every share expands the same campaign file
# (the expansion is deterministic) and flies the runs i with i mod N + 1 == K;
# `skybench campaign merge` refuses shares of another campaign file or another code
# revision, and a set with a share missing. See docs/campaigns.md.
name: campaign

on:
  push:
    branches: [main]
  pull_request:
  workflow_dispatch:
    inputs:
      campaign:
        description: "campaign file"
        default: campaigns/wires.toml

env:
  CAMPAIGN: ${{ github.event.inputs.campaign || 'campaigns/wires.toml' }}
  SHARES: 4
  # Every share records the same revision, so the merge can check they agree.
  SKYBENCH_GIT_REVISION: ${{ github.sha }}

jobs:
  fly:
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        share: [1, 2, 3, 4]
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - uses: Swatinem/rust-cache@v2
      - name: Build the bench and the flight software
        run: cargo build --release -p skybench-harness -p skybench-saa
      - name: Fly share ${{ matrix.share }} of ${{ env.SHARES }}
        # Exit 1 (some runs failed) is a result, not a broken job: the merge decides.
        run: |
          set +e
          target/release/skybench campaign run "$CAMPAIGN" -j "$(nproc)" \
            --partition ${{ matrix.share }}/$SHARES --out out/share-${{ matrix.share }}
          code=$?
          [ $code -le 1 ] || exit $code
      - uses: actions/upload-artifact@v4
        with:
          name: share-${{ matrix.share }}
          path: out/share-${{ matrix.share }}
          retention-days: 14

  merge:
    needs: fly
    if: always()
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - uses: Swatinem/rust-cache@v2
      - run: cargo build --release -p skybench-harness
      - uses: actions/download-artifact@v4
        with:
          path: out
          pattern: share-*
      - name: Merge the shares
        run: |
          target/release/skybench campaign merge out/share-* --out out/campaign
      - name: Check the evidence
        if: always()
        run: cd out/campaign && sha256sum -c --quiet SHA256SUMS
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: campaign
          path: out/campaign
      - name: Test report
        if: always()
        uses: mikepenz/action-junit-report@v4
        with:
          report_paths: out/campaign/runs/junit.xml
