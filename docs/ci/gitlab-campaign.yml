# GitLab CI: one encounter campaign spread over `parallel:` jobs, merged into one
# set of statistics, one JUnit report, one index.html and one SHA256SUMS.
#
# Include from .gitlab-ci.yml (`include: docs/ci/gitlab-campaign.yml`) or copy it.
# GitLab numbers the jobs CI_NODE_INDEX = 1..CI_NODE_TOTAL, exactly the K/N of
# `--partition`. See docs/campaigns.md.
variables:
  CAMPAIGN: campaigns/wires.toml
  # Every share records the same revision, so the merge can check they agree.
  SKYBENCH_GIT_REVISION: $CI_COMMIT_SHA

stages: [fly, merge]

.rust: &rust
  image: rust:latest
  before_script:
    - apt-get update -qq && apt-get install -y -qq pkg-config libfontconfig1-dev fonts-dejavu-core
  cache:
    key: cargo-$CI_COMMIT_REF_SLUG
    paths: [target/, .cargo/]

campaign:fly:
  <<: *rust
  stage: fly
  parallel: 4
  script:
    - cargo build --release -p skybench-harness -p skybench-saa
    # Exit 1 (some runs failed) is a result for the merge, not a broken job.
    - |
      set +e
      target/release/skybench campaign run "$CAMPAIGN" -j "$(nproc)" \
        --partition "$CI_NODE_INDEX/$CI_NODE_TOTAL" --out "out/share-$CI_NODE_INDEX"
      code=$?
      [ $code -le 1 ] || exit $code
  artifacts:
    when: always
    paths: [out/]
    expire_in: 2 weeks

campaign:merge:
  <<: *rust
  stage: merge
  needs: [campaign:fly]
  script:
    - cargo build --release -p skybench-harness
    - target/release/skybench campaign merge out/share-* --out out/campaign
    - (cd out/campaign && sha256sum -c --quiet SHA256SUMS)
  artifacts:
    when: always
    paths: [out/campaign/]
    reports:
      junit: out/campaign/runs/junit.xml
    expire_in: 4 weeks
