# @package _global_
# The thesis pilot (ch. 4), in the protocol language: three participants, frameworks F1, F2, F3
# in the declared order, each over the five-task track × 2 laps, a rest between frameworks, the
# NASA-TLX after each framework and a short usability survey at the end; calibration once per
# participant (the first run's start), fixed seed, paired seeds (every framework meets the same
# random person: participant i gets seed + i).
#
#   exorun protocol=pilot              # the three pilot profiles p1–p3 (SIMULATED)
#   exorun protocol=pilot cohort=30    # 30 participants drawn from the population model
#   exorun protocol=pilot --dry-run    # the schedule only
#
# Participants are SIMULATED (synthetic profiles after thesis Fig 5.3), and so are their
# questionnaire answers (exorun.sim.questionnaire). The same sessions, seeds and records as the
# flat form (protocols/pilot_flat.yaml).
seed: 0

study:
  name: pilot
  participants: [p1, p2, p3]
  conditions: {framework: [f1, f2, f3]}
  order: {framework: declared}
  seeds: paired
  questionnaires:
    usability:
      title: After the study (7-point agreement)
      instructions: "1 = strongly disagree … 7 = strongly agree"
      score: mean
      score_name: usability_mean
      items:
        - {id: understood, text: "The exoskeleton understood what I asked for.", kind: likert, anchors: [strongly disagree, strongly agree]}
        - {id: comfortable, text: "The assistance felt comfortable by the end.", kind: likert, anchors: [strongly disagree, strongly agree]}
        - {id: tiring, text: "Giving feedback was tiring.", kind: likert, reverse: true, anchors: [strongly disagree, strongly agree]}
        - {id: comments, text: "Anything else?", kind: text, required: false}
  sessions:
    - day: 1
      blocks:
        - {calibrate: true}
        - {framework: $framework, track: five_task, laps: 2, questionnaires: [nasa_tlx], rest_s: 300}
        - {questionnaires: [usability]}
  analysis:
    compare: framework
    by: [lap]
  bootstrap_resamples: 2000
  # Population model for cohort=N: participant k starts from profile k mod len(profiles)
  # and every hidden preference, the trunk tilt and the perception weights are jittered.
  population:
    profiles: [p1, p2, p3]
    scale_sd_pct: 3.0
    delay_sd_s: 0.03
    tilt_sd_deg: 2.0
    weight_cv: 0.15
