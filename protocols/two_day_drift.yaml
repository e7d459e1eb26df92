# @package _global_
# Two days, two frameworks, a balanced Latin square (SYNTHETIC participants): the worked example
# of the protocol language (docs/protocols.md). Day 1 calibrates, runs F1 and F3 (each over the
# five-task track × 2 laps, a NASA-TLX after each) and rests 120 s; day 4 runs both again. Half
# the cohort starts with F1, half with F3 (Williams); seeds are paired, so each person meets
# both frameworks with the same random draws.
#
#   exorun protocol=two_day_drift --dry-run     # the schedule, nothing run
#   exorun protocol=two_day_drift               # 12 simulated participants
#   exorun protocol=two_day_drift cohort=2      # a small cohort
study:
  name: two_day_drift
  participants: {cohort: 12}
  order: {framework: balanced_latin_square}
  conditions: {framework: [f1, f3]}
  sessions:
    - day: 1
      blocks:
        - {calibrate: true}
        - {framework: $framework, track: five_task, laps: 2, questionnaires: [nasa_tlx]}
        - {break_s: 120}
    - day: 4
      blocks:
        - {framework: $framework, track: five_task, laps: 2, questionnaires: [nasa_tlx]}
  analysis: {compare: framework, by: [session, lap]}
