# @package _global_
# The loop-vs-bandit ablation (SYNTHETIC participants): which of F3's two parts earns its gains,
# the feedback loop (iterate while the rating is below 5) or the contextual bandit?
#   f3         bandit + loop (the thesis's F3)
#   f3_single  the bandit without the loop: one change per episode
#   f2_loop    the loop without the bandit: F2's few-shot recommender, iterating
#   random_mask  F3's arms, direction mask and loop with bandits that never learn (the control)
# Four frameworks in a balanced Latin square (Williams): every framework follows every other once,
# so carry-over through the participant's store is balanced; 8 participants = two full squares.
# Each framework runs the five-task track × 2 laps with a NASA-TLX after it; paired seeds.
#
#   exorun protocol=loop_vs_bandit --dry-run
#   exorun protocol=loop_vs_bandit              # 8 simulated participants
#   exorun protocol=loop_vs_bandit cohort=16
seed: 0

study:
  name: loop_vs_bandit
  participants: {cohort: 8}
  conditions: {framework: [f3, f3_single, f2_loop, random_mask]}
  order: {framework: balanced_latin_square}
  seeds: paired
  sessions:
    - day: 1
      blocks:
        - {calibrate: true}
        - {framework: $framework, track: five_task, laps: 2, questionnaires: [nasa_tlx], rest_s: 120}
  analysis:
    compare: framework
    by: [lap]
    metrics: [one_shot_rate, mean_terminal_likert, iterations_to_satisfaction, regret, satisfied_rate]
    controls: {f3: random_mask}
  bootstrap_resamples: 1000
