# Two disjoint LinUCB bandits per participant (scale, delay).
_target_: exorun.bandit.settings.BanditSettings
scale_arms: 7                  # arms spread evenly over scale_range_pct (ends included)
delay_arms: 7
scale_range_pct: [0.0, 30.0]   # must lie within the device's 0–30 %
delay_range_s: [0.0, 0.3]      # must lie within 0–0.3 s
alpha: 0.1                     # UCB exploration weight, chosen on TUNING participants only (cohort seed 7000, scripts/tune_bandit_alpha.py: highest terminal Likert, lowest regret of 0.05–1)
ridge: 1.0                     # ridge λ (prior precision)
mask: strict                   # direction mask: strict (beyond current) | inclusive (thesis: at or beyond) | off
credit: acted                  # which bandits learn from a rating: acted (the one(s) changed) | both
context: [task, grade, exertion]  # one-hot blocks after the bias; `environment` may be added
