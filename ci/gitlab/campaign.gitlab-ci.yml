# A rehearsal campaign on GitLab CI: `parallel: 4` starts four copies of the shard job with
# CI_NODE_INDEX (1-4) and CI_NODE_TOTAL (4), which `--shard auto` reads; the merge job joins
# their artifacts and publishes the JUnit report. Include it from .gitlab-ci.yml:
#   include: { local: ci/gitlab/campaign.gitlab-ci.yml }
stages:
  - campaign
  - report

variables:
  CAMPAIGN: config/campaigns/estop-sweep.toml

campaign-shard:
  stage: campaign
  image: rust:1-bookworm
  parallel: 4
  script:
    - cargo build --release --locked
    - target/release/hoistsim scenario "$CAMPAIGN" --shard auto --retries 2 --out "shard-$CI_NODE_INDEX"
  artifacts:
    when: always
    paths:
      - shard-*/

campaign-merge:
  stage: report
  image: rust:1-bookworm
  when: always
  needs:
    - job: campaign-shard
      artifacts: true
  script:
    - cargo build --release --locked
    - target/release/hoistsim campaign merge --out merged shard-*
  artifacts:
    when: always
    paths:
      - merged/
    reports:
      junit: merged/junit.xml
