# The simulated participant's speech lexicon (read by exorun.sim.speech).
#
# Every entry has a stable `id` and a fixed `split`: dev or heldout. The heldout entries are never
# used to develop or tune the interpreter; tests and benchmarks may measure on them, never train on
# them. The interpreter's developers read and use the dev split only. Ids are part of the contract:
# never renumber or move an entry between splits (that would leak heldout phrasings into dev).
#
# Frames are sentence templates for one (parameter, direction) cell. A placeholder is `{slot}` or
# `{slot.form}`. `{deg.too}`, `{deg.more}`, `{deg.post}` and `{deg_enough}` carry the intensity
# (sometimes silently), `{still}` appears after a "better" or "same" comparison, and `{soft}` is
# where an inner hedge ("kind of") may go.
# Polar slots have a `pole`: the direction that "more of this word" means. Their forms read:
#   too    → "too X", "so X", "this X": an excess of the pole, so the request is the opposite way
#   enough → "not X enough": a lack of the pole, so the request is the pole's way
#   more   → "Xer", "more X": the pole's way
#   text   → said as is: the pole's way
# A frame with `neg: true` says it through a negation. The loader checks every polar placeholder
# against its frame's label.

version: 1

slots:
  # -- key words: synonyms split between dev and heldout -------------------------------------------
  scale_high:
    parameter: scale
    pole: increase
    key: true
    entries:
      - {id: w.scale_high.strong, split: dev, too: strong, enough: strong, more: stronger}
      - {id: w.scale_high.firm, split: dev, too: firm, enough: firm, more: firmer}
      - {id: w.scale_high.big, split: dev, too: big, enough: big, more: bigger}
      - {id: w.scale_high.powerful, split: heldout, too: powerful, enough: powerful, more: more powerful}
      - {id: w.scale_high.forceful, split: heldout, too: forceful, enough: forceful, more: more forceful}
      - {id: w.scale_high.intense, split: heldout, too: intense, enough: intense}
  scale_low:
    parameter: scale
    pole: decrease
    key: true
    entries:
      - {id: w.scale_low.weak, split: dev, too: weak, more: weaker}
      - {id: w.scale_low.gentle, split: dev, too: gentle, enough: gentle, more: gentler}
      - {id: w.scale_low.soft, split: dev, too: soft, enough: soft, more: softer}
      - {id: w.scale_low.wimpy, split: dev, too: wimpy}
      - {id: w.scale_low.light, split: heldout, too: light, enough: light, more: lighter}
      - {id: w.scale_low.mild, split: heldout, too: mild, enough: mild, more: milder}
      - {id: w.scale_low.faint, split: heldout, too: faint}
  scale_high_adv:
    parameter: scale
    pole: increase
    key: true
    entries:
      - {id: w.scale_high_adv.hard, split: dev, too: hard, enough: hard, more: harder}
      - {id: w.scale_high_adv.strongly, split: dev, too: strongly, enough: strongly, more: more strongly}
      - {id: w.scale_high_adv.forcefully, split: heldout, too: forcefully, enough: forcefully, more: more forcefully}
      - {id: w.scale_high_adv.aggressively, split: heldout, too: aggressively, more: more aggressively}
  scale_low_adv:
    parameter: scale
    pole: decrease
    key: true
    entries:
      - {id: w.scale_low_adv.gently, split: dev, too: gently, more: more gently}
      - {id: w.scale_low_adv.softly, split: dev, too: softly, more: more softly}
      - {id: w.scale_low_adv.little, split: dev, too: little}
      - {id: w.scale_low_adv.lightly, split: heldout, too: lightly, more: more lightly}
      - {id: w.scale_low_adv.timidly, split: heldout, too: timidly}
  delay_early:  # said of when the push comes: the early pole is less delay
    parameter: delay
    pole: decrease
    key: true
    entries:
      - {id: w.delay_early.early, split: dev, too: early, enough: early, more: earlier}
      - {id: w.delay_early.fast, split: dev, too: fast, enough: fast, more: faster}
      - {id: w.delay_early.soon, split: heldout, too: soon, enough: soon, more: sooner}
      - {id: w.delay_early.quick, split: heldout, too: quick, enough: quick, more: quicker}
  delay_late:
    parameter: delay
    pole: increase
    key: true
    entries:
      - {id: w.delay_late.late, split: dev, too: late, enough: late, more: later}
      - {id: w.delay_late.slow, split: heldout, too: slow}
  delay_early_state:  # how an early push feels
    parameter: delay
    pole: decrease
    key: true
    entries:
      - {id: w.delay_early_state.rushed, split: dev, too: rushed}
      - {id: w.delay_early_state.eager, split: dev, too: eager}
      - {id: w.delay_early_state.hasty, split: heldout, too: hasty}
      - {id: w.delay_early_state.jumpy, split: heldout, too: jumpy}
  delay_late_state:  # how a late push feels
    parameter: delay
    pole: increase
    key: true
    entries:
      - {id: w.delay_late_state.laggy, split: dev, too: laggy}
      - {id: w.delay_late_state.sluggish, split: heldout, too: sluggish}
      - {id: w.delay_late_state.delayed, split: heldout, too: delayed}
  gait_before:  # the push lands before this moment of the step: it is early, so it should come later
    parameter: delay
    pole: increase
    key: true
    entries:
      - {id: w.gait_before.leg_ready, split: dev, text: before my leg is ready}
      - {id: w.gait_before.foot_down, split: dev, text: before my foot is even down}
      - {id: w.gait_before.foot_flat, split: dev, text: while my foot is still flat on the ground}
      - {id: w.gait_before.still_planted, split: heldout, text: while my heel's still planted}
      - {id: w.gait_before.started_step, split: heldout, text: before I've even started the step}
  gait_after:  # the push lands after this moment: it is late, so it should come earlier
    parameter: delay
    pole: decrease
    key: true
    entries:
      - {id: w.gait_after.pushed_off, split: dev, text: after I've already pushed off}
      - {id: w.gait_after.leg_swinging, split: dev, text: once my leg is already swinging}
      - {id: w.gait_after.step_over, split: dev, text: when my step is basically over}
      - {id: w.gait_after.halfway, split: heldout, text: once I'm halfway through the stride}
      - {id: w.gait_after.toes_left, split: heldout, text: after my toes have left the floor}
  push:  # the assistance, as a noun (mass or singular, used without an article of its own)
    key: true
    entries:
      - {id: w.push.push, split: dev, text: push}
      - {id: w.push.help, split: dev, text: help}
      - {id: w.push.support, split: dev, text: support}
      - {id: w.push.boost, split: dev, text: boost}
      - {id: w.push.assistance, split: heldout, text: assistance}
      - {id: w.push.assist, split: heldout, text: assist}
      - {id: w.push.torque, split: heldout, text: torque}
  push_verb:
    key: true
    entries:
      - {id: w.push_verb.push, split: dev, s: pushes, base: push, ing: pushing}
      - {id: w.push_verb.help, split: dev, s: helps, base: help, ing: helping}
      - {id: w.push_verb.assist, split: heldout, s: assists, base: assist, ing: assisting}
      - {id: w.push_verb.pull, split: heldout, s: pulls, base: pull, ing: pulling}
  arrive:  # when the push happens
    key: true
    entries:
      - {id: w.arrive.come, split: dev, s: comes, base: come, ing: coming}
      - {id: w.arrive.kick_in, split: dev, s: kicks in, base: kick in, ing: kicking in}
      - {id: w.arrive.fire, split: dev, s: fires, base: fire, ing: firing}
      - {id: w.arrive.hit, split: dev, s: hits, base: hit, ing: hitting}
      - {id: w.arrive.arrive, split: heldout, s: arrives, base: arrive, ing: arriving}
      - {id: w.arrive.start, split: heldout, s: starts, base: start, ing: starting}
      - {id: w.arrive.engage, split: heldout, s: engages, base: engage, ing: engaging}
      - {id: w.arrive.go_off, split: heldout, s: goes off, base: go off, ing: going off}
  subject:  # the device, by name (frames also say plain "it")
    key: true
    entries:
      - {id: w.subject.exo, split: dev, text: the exo, is: the exo's}
      - {id: w.subject.device, split: dev, text: the device, is: the device is}
      - {id: w.subject.thing, split: dev, text: this thing, is: this thing's}
      - {id: w.subject.motor, split: heldout, text: the motor, is: the motor's}
      - {id: w.subject.robot, split: heldout, text: the robot, is: the robot's}
      - {id: w.subject.suit, split: heldout, text: the suit, is: the suit's}
  num_dir:  # after an amount: "five percent more" (function words such as more/less: not key words)
    entries:
      - {id: w.num_dir.more, split: dev, parameter: scale, direction: increase, text: more}
      - {id: w.num_dir.stronger, split: dev, parameter: scale, direction: increase, text: stronger}
      - {id: w.num_dir.extra, split: heldout, parameter: scale, direction: increase, text: extra}
      - {id: w.num_dir.higher, split: heldout, parameter: scale, direction: increase, text: higher}
      - {id: w.num_dir.less, split: dev, parameter: scale, direction: decrease, text: less}
      - {id: w.num_dir.weaker, split: dev, parameter: scale, direction: decrease, text: weaker}
      - {id: w.num_dir.lower, split: heldout, parameter: scale, direction: decrease, text: lower}
      - {id: w.num_dir.lighter, split: heldout, parameter: scale, direction: decrease, text: lighter}
      - {id: w.num_dir.later, split: dev, parameter: delay, direction: increase, text: later}
      - {id: w.num_dir.later_step, split: dev, parameter: delay, direction: increase, text: later in the step}
      - {id: w.num_dir.more_delay, split: heldout, parameter: delay, direction: increase, text: more delay}
      - {id: w.num_dir.extra_wait, split: heldout, parameter: delay, direction: increase, text: of extra wait}
      - {id: w.num_dir.earlier, split: dev, parameter: delay, direction: decrease, text: earlier}
      - {id: w.num_dir.earlier_step, split: dev, parameter: delay, direction: decrease, text: earlier in the step}
      - {id: w.num_dir.sooner, split: heldout, parameter: delay, direction: decrease, text: sooner}
      - {id: w.num_dir.less_delay, split: heldout, parameter: delay, direction: decrease, text: less delay}

  # -- how much: intensity modifiers (medium is mostly unsaid) ---------------------------------------
  deg:  # `too`: before "too" ("a bit too"); `more`: before a comparative ("a bit stronger", "a bit more"); `post`: after a verb ("turn it up a bit")
    entries:
      - {id: d.a_bit, split: dev, intensity: small, too: a bit, more: a bit, post: a bit}
      - {id: d.a_little, split: dev, intensity: small, too: a little, more: a little, post: a little}
      - {id: d.slightly, split: dev, intensity: small, too: slightly, more: slightly, post: slightly}
      - {id: d.a_tiny_bit, split: dev, intensity: small, too: a tiny bit, more: a tiny bit, post: a tiny bit}
      - {id: d.a_tad, split: heldout, intensity: small, too: a tad, more: a tad, post: a tad}
      - {id: d.a_touch, split: heldout, intensity: small, too: a touch, more: a touch, post: a touch}
      - {id: d.a_hair, split: heldout, intensity: small, too: just a hair, more: just a hair, post: just a hair}
      - {id: d.somewhat, split: dev, intensity: medium, too: somewhat, more: somewhat, post: somewhat}
      - {id: d.a_fair_bit, split: dev, intensity: medium, too: a fair bit, more: a fair bit, post: a fair bit}
      - {id: d.rather, split: heldout, intensity: medium, too: rather, more: rather}
      - {id: d.noticeably, split: heldout, intensity: medium, too: noticeably, more: noticeably, post: noticeably}
      - {id: d.way, split: dev, intensity: large, too: way, more: way}
      - {id: d.a_lot, split: dev, intensity: large, more: a lot, post: a lot}
      - {id: d.much, split: dev, intensity: large, too: much, more: much}
      - {id: d.far, split: heldout, intensity: large, too: far, more: far}
      - {id: d.loads, split: heldout, intensity: large, more: loads, post: loads}
      - {id: d.a_whole_lot, split: heldout, intensity: large, more: a whole lot, post: a whole lot}
  deg_enough:  # between "not" and "X enough"
    entries:
      - {id: de.quite, split: dev, intensity: small, text: quite}
      - {id: de.exactly, split: heldout, intensity: small, text: exactly}
      - {id: de.really, split: dev, intensity: medium, text: really}
      - {id: de.nearly, split: dev, intensity: large, text: nearly}
      - {id: de.anywhere_near, split: dev, intensity: large, text: anywhere near}
      - {id: de.remotely, split: heldout, intensity: large, text: remotely}
      - {id: de.even_close_to, split: heldout, intensity: large, text: even close to}

  # -- style ---------------------------------------------------------------------------------------
  filler:
    entries:
      - {id: fi.um, split: dev, text: "um,"}
      - {id: fi.uh, split: dev, text: "uh,"}
      - {id: fi.hmm, split: dev, text: "hmm,"}
      - {id: fi.okay_so, split: dev, text: okay so}
      - {id: fi.so, split: dev, text: "so,"}
      - {id: fi.well, split: dev, text: "well,"}
      - {id: fi.like, split: dev, text: "like,"}
      - {id: fi.right_so, split: dev, text: "right, so"}
      - {id: fi.er, split: heldout, text: "er,"}
      - {id: fi.erm, split: heldout, text: "erm,"}
      - {id: fi.ah, split: heldout, text: "ah,"}
      - {id: fi.oh, split: heldout, text: "oh,"}
      - {id: fi.yeah_so, split: heldout, text: yeah so}
      - {id: fi.okay_um, split: heldout, text: "okay, um,"}
  hedge:  # `moods`: the frames it fits (statement, imperative, question)
    entries:
      - {id: h.i_think, split: dev, position: prefix, moods: [statement], text: I think}
      - {id: h.i_feel_like, split: dev, position: prefix, moods: [statement], text: I feel like}
      - {id: h.i_guess, split: dev, position: prefix, moods: [statement], text: I guess}
      - {id: h.maybe, split: dev, position: prefix, moods: [statement, imperative], text: maybe}
      - {id: h.kind_of, split: dev, position: inner, text: kind of}
      - {id: h.sort_of, split: dev, position: inner, text: sort of}
      - {id: h.suffix_i_think, split: dev, position: suffix, moods: [statement], text: ", I think"}
      - {id: h.suffix_i_guess, split: dev, position: suffix, moods: [statement, imperative], text: ", I guess"}
      - {id: h.it_seems_like, split: heldout, position: prefix, moods: [statement], text: it seems like}
      - {id: h.i_reckon, split: heldout, position: prefix, moods: [statement], text: I reckon}
      - {id: h.perhaps, split: heldout, position: prefix, moods: [statement, imperative], text: perhaps}
      - {id: h.kinda, split: heldout, position: inner, text: kinda}
      - {id: h.sorta, split: heldout, position: inner, text: sorta}
      - {id: h.suffix_not_sure, split: heldout, position: suffix, moods: [statement, imperative, question], text: ", not sure though"}
  disfluency:  # {w}: the request's first word, {w2}: its first two words, {all}: the whole request
    entries:
      - {id: df.repeat_comma, split: dev, pattern: "{w}, {w}"}
      - {id: df.repeat_uh, split: dev, pattern: "{w}, uh, {w}"}
      - {id: df.restart_dash, split: dev, pattern: "{w2}— {all}"}
      - {id: df.repeat_plain, split: heldout, pattern: "{w} {w}"}
      - {id: df.repeat_dots, split: heldout, pattern: "{w}... {w}"}
      - {id: df.restart_i_mean, split: heldout, pattern: "{w2}, I mean, {all}"}
  comparison:  # against the setting walked before this one
    entries:
      - {id: c.better_than_before, split: dev, comparison: better, position: prefix, text: "better than before, but"}
      - {id: c.improvement, split: dev, comparison: better, position: prefix, text: "okay, that's an improvement, but"}
      - {id: c.that_helped, split: dev, comparison: better, position: prefix, text: "that helped, but"}
      - {id: c.nicer_than_last, split: dev, comparison: better, position: prefix, text: "yeah, nicer than the last one, but"}
      - {id: c.better_though, split: dev, comparison: better, position: suffix, text: "— better than before though"}
      - {id: c.right_direction, split: heldout, comparison: better, position: prefix, text: "that's a step in the right direction, but"}
      - {id: c.getting_there, split: heldout, comparison: better, position: prefix, text: "it's getting there, but"}
      - {id: c.improved_on_last, split: heldout, comparison: better, position: suffix, text: ", even if it's improved on the previous one"}
      - {id: c.made_it_worse, split: dev, comparison: worse, position: prefix, text: "that made it worse."}
      - {id: c.ugh_worse, split: dev, comparison: worse, position: prefix, text: "ugh, that's worse than before."}
      - {id: c.no_that_was_worse, split: dev, comparison: worse, position: prefix, text: "no, that was worse,"}
      - {id: c.worse_suffix, split: dev, comparison: worse, position: suffix, text: "— that made it worse"}
      - {id: c.previous_nicer, split: heldout, comparison: worse, position: prefix, text: "the previous one felt nicer."}
      - {id: c.gone_backwards, split: heldout, comparison: worse, position: prefix, text: "that's gone backwards,"}
      - {id: c.preferred_previous, split: heldout, comparison: worse, position: suffix, text: ", I preferred the previous one"}
      - {id: c.about_the_same, split: dev, comparison: same, position: prefix, text: "about the same as before,"}
      - {id: c.no_difference, split: dev, comparison: same, position: prefix, text: "I don't notice a difference,"}
      - {id: c.same_as_last, split: dev, comparison: same, position: suffix, text: ", same as last time"}
      - {id: c.no_real_change, split: heldout, comparison: same, position: prefix, text: "hmm, no real change,"}
      - {id: c.identical, split: heldout, comparison: same, position: prefix, text: "that feels identical to the previous one,"}
      - {id: c.no_different, split: heldout, comparison: same, position: suffix, text: ", it's no different from before"}
  task:  # everyday words for the five tasks of the track
    entries:
      - {id: t.level.flat, split: dev, task: level_ground_walking, text: on the flat}
      - {id: t.level.level_ground, split: dev, task: level_ground_walking, text: walking on level ground}
      - {id: t.level.normally, split: dev, task: level_ground_walking, text: just walking normally}
      - {id: t.level.floor_here, split: heldout, task: level_ground_walking, text: when I'm walking on the floor here}
      - {id: t.level.even_bit, split: heldout, task: level_ground_walking, text: on this even bit}
      - {id: t.ramp_up.up_the_ramp, split: dev, task: ramp_ascent, text: going up the ramp}
      - {id: t.ramp_up.way_up, split: dev, task: ramp_ascent, text: on the way up the ramp}
      - {id: t.ramp_up.up_this_slope, split: dev, task: ramp_ascent, text: up this slope}
      - {id: t.ramp_up.uphill, split: heldout, task: ramp_ascent, text: walking uphill}
      - {id: t.ramp_up.incline, split: heldout, task: ramp_ascent, text: climbing the incline}
      - {id: t.ramp_down.down_the_ramp, split: dev, task: ramp_descent, text: going down the ramp}
      - {id: t.ramp_down.down_the_slope, split: dev, task: ramp_descent, text: coming down the slope}
      - {id: t.ramp_down.way_down, split: dev, task: ramp_descent, text: on the way down the ramp}
      - {id: t.ramp_down.downhill, split: heldout, task: ramp_descent, text: walking downhill}
      - {id: t.ramp_down.decline, split: heldout, task: ramp_descent, text: heading down the incline}
      - {id: t.stairs_up.these_stairs, split: dev, task: stair_ascent, text: on these stairs}
      - {id: t.stairs_up.up_the_stairs, split: dev, task: stair_ascent, text: going up the stairs}
      - {id: t.stairs_up.climbing_steps, split: dev, task: stair_ascent, text: climbing the steps}
      - {id: t.stairs_up.upstairs, split: heldout, task: stair_ascent, text: walking upstairs}
      - {id: t.stairs_up.stepping_up, split: heldout, task: stair_ascent, text: when I'm stepping up each stair}
      - {id: t.stairs_down.down_the_stairs, split: dev, task: stair_descent, text: going down the stairs}
      - {id: t.stairs_down.down_the_steps, split: dev, task: stair_descent, text: coming down the steps}
      - {id: t.stairs_down.way_down, split: dev, task: stair_descent, text: on the way down the stairs}
      - {id: t.stairs_down.downstairs, split: heldout, task: stair_descent, text: walking downstairs}
      - {id: t.stairs_down.stepping_down, split: heldout, task: stair_descent, text: when I'm stepping down each stair}

  # -- numbers: an amount and its direction word -----------------------------------------------------
  number:
    entries:
      - {id: n.maybe_like, split: dev, mood: question, text: "maybe like {amount} {num_dir}?"}
      - {id: n.can_you_do, split: dev, mood: question, text: "can you do {amount} {num_dir}?"}
      - {id: n.try, split: dev, mood: imperative, text: "try {amount} {num_dir}"}
      - {id: n.would_be_good, split: heldout, mood: statement, text: "{amount} {num_dir} would be good"}
      - {id: n.something_like, split: heldout, mood: statement, text: "something like {amount} {num_dir}"}
  amount:  # `low`..`high`: percent of scale, or seconds of delay
    entries:
      - {id: a.scale.two, split: dev, parameter: scale, intensity: small, low: 2, high: 2, text: two percent}
      - {id: a.scale.two_three, split: dev, parameter: scale, intensity: small, low: 2, high: 3, text: two or three percent}
      - {id: a.scale.couple, split: heldout, parameter: scale, intensity: small, low: 2, high: 2, text: a couple of percent}
      - {id: a.scale.three, split: heldout, parameter: scale, intensity: small, low: 3, high: 3, text: three percent}
      - {id: a.scale.five, split: dev, parameter: scale, intensity: medium, low: 5, high: 5, text: five percent}
      - {id: a.scale.four, split: dev, parameter: scale, intensity: medium, low: 4, high: 4, text: four percent}
      - {id: a.scale.four_five, split: heldout, parameter: scale, intensity: medium, low: 4, high: 5, text: four or five percent}
      - {id: a.scale.ten, split: dev, parameter: scale, intensity: large, low: 10, high: 10, text: ten percent}
      - {id: a.scale.eight, split: dev, parameter: scale, intensity: large, low: 8, high: 8, text: eight percent}
      - {id: a.scale.six_seven, split: heldout, parameter: scale, intensity: large, low: 6, high: 7, text: six or seven percent}
      - {id: a.scale.good_ten, split: heldout, parameter: scale, intensity: large, low: 10, high: 10, text: a good ten percent}
      - {id: a.delay.twenty_ms, split: dev, parameter: delay, intensity: small, low: 0.02, high: 0.02, text: twenty milliseconds}
      - {id: a.delay.couple_hundredths, split: dev, parameter: delay, intensity: small, low: 0.02, high: 0.02, text: a couple hundredths of a second}
      - {id: a.delay.thirty_ms, split: heldout, parameter: delay, intensity: small, low: 0.03, high: 0.03, text: thirty milliseconds}
      - {id: a.delay.two_three_hundredths, split: heldout, parameter: delay, intensity: small, low: 0.02, high: 0.03, text: two or three hundredths of a second}
      - {id: a.delay.fifty_ms, split: dev, parameter: delay, intensity: medium, low: 0.05, high: 0.05, text: fifty milliseconds}
      - {id: a.delay.forty_ms, split: heldout, parameter: delay, intensity: medium, low: 0.04, high: 0.04, text: forty milliseconds}
      - {id: a.delay.half_tenth, split: heldout, parameter: delay, intensity: medium, low: 0.05, high: 0.05, text: half a tenth of a second}
      - {id: a.delay.tenth, split: dev, parameter: delay, intensity: large, low: 0.1, high: 0.1, text: a tenth of a second}
      - {id: a.delay.hundred_ms, split: dev, parameter: delay, intensity: large, low: 0.1, high: 0.1, text: a hundred milliseconds}
      - {id: a.delay.eighty_ms, split: heldout, parameter: delay, intensity: large, low: 0.08, high: 0.08, text: eighty milliseconds}
      - {id: a.delay.sixty_seventy_ms, split: heldout, parameter: delay, intensity: large, low: 0.06, high: 0.07, text: sixty or seventy milliseconds}

# -- sentence frames, by cell: parameter → direction → frames ------------------------------------------
# `mood`: statement (default), imperative or question; `neg: true`: said through a negation.
frames:
  scale:
    increase:
      - {id: f.scale_up.too_weak, split: dev, text: "it's {still} {deg.too} too {scale_low.too}"}
      - {id: f.scale_up.not_enough, split: dev, neg: true, text: "it's {still} not {deg_enough} {scale_high.enough} enough"}
      - {id: f.scale_up.the_push_too_weak, split: dev, text: "the {push} is {still} {deg.too} too {scale_low.too}"}
      - {id: f.scale_up.make_it, split: dev, mood: question, text: "can you make it {deg.more} {scale_high.more}?"}
      - {id: f.scale_up.i_need_more, split: dev, text: "I need {deg.more} more {push}"}
      - {id: f.scale_up.could_use, split: dev, text: "I could use {deg.more} more {push}"}
      - {id: f.scale_up.turn_up, split: dev, mood: imperative, text: "turn it up {deg.post}"}
      - {id: f.scale_up.verb_too_gently, split: dev, text: "it {soft} {push_verb.s} {deg.too} too {scale_low_adv.too}"}
      - {id: f.scale_up.could_push_harder, split: dev, text: "it could {push_verb.base} {deg.more} {scale_high_adv.more}"}
      - {id: f.scale_up.barely_notice, split: dev, text: "I barely notice it's on"}
      - {id: f.scale_up.not_doing_much, split: dev, neg: true, text: "it's {still} not doing much for me"}
      - {id: f.scale_up.more_please, split: dev, mood: imperative, text: "{deg.more} more {push}, please"}
      - {id: f.scale_up.give_me_more, split: dev, mood: question, text: "could you give me {deg.more} more {push}?"}
      - {id: f.scale_up.want_it, split: dev, text: "I want it {deg.more} {scale_high.more}"}
      - {id: f.scale_up.feels_too_weak, split: dev, text: "it {soft} feels {deg.too} too {scale_low.too}"}
      - {id: f.scale_up.shouldnt_be_this, split: dev, neg: true, text: "it shouldn't be this {scale_low.too}"}
      - {id: f.scale_up.doing_the_work, split: dev, text: "I'm {still} doing most of the work myself"}
      - {id: f.scale_up.bump_up, split: dev, mood: imperative, text: "bump it up {deg.post}"}
      - {id: f.scale_up.doesnt_give_enough, split: dev, neg: true, text: "it doesn't give me {deg_enough} enough {push}"}
      - {id: f.scale_up.subject_isnt_doing_enough, split: dev, neg: true, text: "{subject} {still} isn't doing enough"}
      - {id: f.scale_up.subject_feels_too, split: heldout, text: "the {push} {soft} feels {deg.too} too {scale_low.too}"}
      - {id: f.scale_up.subject_not_enough, split: heldout, neg: true, text: "{subject.is} {still} not {deg_enough} {scale_high.enough} enough"}
      - {id: f.scale_up.could_it_verb, split: heldout, mood: question, text: "could it {push_verb.base} {deg.more} {scale_high_adv.more}?"}
      - {id: f.scale_up.id_like_more, split: heldout, text: "I'd like {deg.more} more {push} from {subject}"}
      - {id: f.scale_up.hardly_tell, split: heldout, neg: true, text: "I can hardly tell {subject.is} even there"}
      - {id: f.scale_up.isnt_verbing_enough, split: heldout, neg: true, text: "it isn't {push_verb.ing} {deg_enough} {scale_high_adv.enough} enough"}
      - {id: f.scale_up.crank_up, split: heldout, mood: imperative, text: "crank it up {deg.post}"}
      - {id: f.scale_up.theres_not_enough, split: heldout, neg: true, text: "there's {still} not {deg_enough} enough {push}"}
      - {id: f.scale_up.easy_on_me, split: heldout, text: "{subject.is} {still} {deg.too} too easy on me"}
      - {id: f.scale_up.carrying_my_leg, split: heldout, text: "I'm basically carrying my own leg here"}
      - {id: f.scale_up.subject_too_light, split: heldout, text: "{subject} {soft} seems {deg.too} too {scale_low.too}"}
      - {id: f.scale_up.could_you_raise, split: heldout, mood: question, text: "could you raise the {push} {deg.post}?"}
      - {id: f.scale_up.subject_verb_too_timidly, split: heldout, text: "{subject} {push_verb.s} {deg.too} too {scale_low_adv.too}"}
    decrease:
      - {id: f.scale_down.too_strong, split: dev, text: "it's {still} {deg.too} too {scale_high.too}"}
      - {id: f.scale_down.the_push_too_strong, split: dev, text: "the {push} is {still} {deg.too} too {scale_high.too}"}
      - {id: f.scale_down.make_it, split: dev, mood: question, text: "can you make it {deg.more} {scale_low.more}?"}
      - {id: f.scale_down.i_need_less, split: dev, text: "I need {deg.more} less {push}"}
      - {id: f.scale_down.not_gentle_enough, split: dev, neg: true, text: "it's {still} not {deg_enough} {scale_low.enough} enough"}
      - {id: f.scale_down.dont_need_it_this, split: dev, neg: true, text: "I don't need it this {scale_high.too}"}
      - {id: f.scale_down.verb_too_hard, split: dev, text: "it {soft} {push_verb.s} {deg.too} too {scale_high_adv.too}"}
      - {id: f.scale_down.turn_down, split: dev, mood: imperative, text: "turn it down {deg.post}"}
      - {id: f.scale_down.yanking, split: dev, text: "it's {soft} yanking my leg forward"}
      - {id: f.scale_down.too_much, split: dev, text: "it's {still} {deg.too} too much for me"}
      - {id: f.scale_down.less_please, split: dev, mood: imperative, text: "{deg.more} less {push}, please"}
      - {id: f.scale_down.shouldnt_verb_so, split: dev, neg: true, text: "it shouldn't {push_verb.base} so {scale_high_adv.too}"}
      - {id: f.scale_down.overpowering, split: dev, text: "it's {soft} overpowering my leg"}
      - {id: f.scale_down.id_like_it, split: dev, text: "I'd like it {deg.more} {scale_low.more}"}
      - {id: f.scale_down.tone_down, split: dev, mood: imperative, text: "tone it down {deg.post}"}
      - {id: f.scale_down.fighting_me, split: dev, text: "it {soft} feels like it's fighting me, it's too {scale_high.too}"}
      - {id: f.scale_down.feels_too_strong, split: dev, text: "the {push} {soft} feels {deg.too} too {scale_high.too}"}
      - {id: f.scale_down.dont_want_that_much, split: dev, neg: true, text: "I don't want that much {push}"}
      - {id: f.scale_down.have_it_verb, split: dev, mood: question, text: "could you have it {push_verb.base} {deg.more} {scale_low_adv.more}?"}
      - {id: f.scale_down.pushing_my_leg_around, split: dev, text: "{subject.is} {soft} pushing my leg around"}
      - {id: f.scale_down.subject_too, split: heldout, text: "{subject.is} {still} {deg.too} too {scale_high.too}"}
      - {id: f.scale_down.could_it_verb, split: heldout, mood: question, text: "could it {push_verb.base} {deg.more} {scale_low_adv.more}?"}
      - {id: f.scale_down.doesnt_have_to, split: heldout, neg: true, text: "it doesn't have to {push_verb.base} so {scale_high_adv.too}"}
      - {id: f.scale_down.subject_not_enough, split: heldout, neg: true, text: "{subject.is} {still} not {deg_enough} {scale_low.enough} enough"}
      - {id: f.scale_down.dial_back, split: heldout, mood: imperative, text: "dial it back {deg.post}"}
      - {id: f.scale_down.ease_off, split: heldout, mood: imperative, text: "ease off on the {push} {deg.post}"}
      - {id: f.scale_down.shoving, split: heldout, text: "{subject.is} {soft} shoving me along"}
      - {id: f.scale_down.rather_it_wasnt, split: heldout, neg: true, text: "I'd rather it wasn't so {scale_high.too}"}
      - {id: f.scale_down.prefer_less, split: heldout, text: "I'd prefer {deg.more} less {push}"}
      - {id: f.scale_down.subject_seems_too, split: heldout, text: "{subject} {soft} seems {deg.too} too {scale_high.too}"}
      - {id: f.scale_down.lower_the, split: heldout, mood: question, text: "could you lower the {push} {deg.post}?"}
  delay:
    increase:  # the push comes too early: it should come later
      - {id: f.delay_up.too_early, split: dev, text: "it's {still} {deg.too} too {delay_early.too}"}
      - {id: f.delay_up.arrives_too_early, split: dev, text: "it {still} {arrive.s} {deg.too} too {delay_early.too}"}
      - {id: f.delay_up.before_ready, split: dev, text: "the {push} {soft} {arrive.s} {gait_before}"}
      - {id: f.delay_up.make_it_later, split: dev, mood: question, text: "can you make it {arrive.base} {deg.more} {delay_late.more}?"}
      - {id: f.delay_up.before_im_ready, split: dev, text: "it {soft} {arrive.s} before I'm ready"}
      - {id: f.delay_up.shouldnt_so_early, split: dev, neg: true, text: "it shouldn't {arrive.base} so {delay_early.too}"}
      - {id: f.delay_up.not_late_enough, split: dev, neg: true, text: "it doesn't {arrive.base} {deg_enough} {delay_late.enough} enough"}
      - {id: f.delay_up.timing_later, split: dev, text: "I'd like the timing {deg.more} {delay_late.more}"}
      - {id: f.delay_up.timing_too_early, split: dev, text: "the timing is {still} {deg.too} too {delay_early.too}"}
      - {id: f.delay_up.feels_rushed, split: dev, text: "it {soft} feels {deg.too} too {delay_early_state.too}"}
      - {id: f.delay_up.wait_longer, split: dev, mood: imperative, text: "wait {deg.post} longer before it {arrive.s}"}
      - {id: f.delay_up.not_ready, split: dev, neg: true, text: "I'm not ready for it when it {arrive.s}"}
      - {id: f.delay_up.later_please, split: dev, mood: imperative, text: "{deg.more} {delay_late.more}, please"}
      - {id: f.delay_up.jumping_the_gun, split: dev, text: "it's {soft} jumping the gun"}
      - {id: f.delay_up.can_it_wait, split: dev, mood: question, text: "it {arrive.s} {gait_before}, can it wait {deg.post}?"}
      - {id: f.delay_up.move_later, split: dev, mood: imperative, text: "move the {push} {deg.post} {delay_late.more}"}
      - {id: f.delay_up.ahead_of_me, split: dev, text: "the {push} is {still} {soft} ahead of me"}
      - {id: f.delay_up.no_time, split: dev, neg: true, text: "it doesn't give my leg time to get going"}
      - {id: f.delay_up.subject_ahead_of_step, split: dev, text: "{subject.is} {soft} out ahead of my step"}
      - {id: f.delay_up.subject_too_soon, split: heldout, text: "the {push} {still} {arrive.s} {deg.too} too {delay_early.too}"}
      - {id: f.delay_up.hold_off, split: heldout, mood: question, text: "could you hold off {deg.post} before it {arrive.s}?"}
      - {id: f.delay_up.while_planted, split: heldout, text: "{subject.is} {soft} {arrive.ing} {gait_before}"}
      - {id: f.delay_up.doesnt_wait_long_enough, split: heldout, neg: true, text: "it doesn't wait {deg_enough} long enough"}
      - {id: f.delay_up.delay_it, split: heldout, mood: imperative, text: "delay it {deg.post} more"}
      - {id: f.delay_up.shouldnt_feel_so, split: heldout, neg: true, text: "it shouldn't feel so {delay_early_state.too}"}
      - {id: f.delay_up.shift_timing_back, split: heldout, mood: imperative, text: "shift the timing back {deg.post}"}
      - {id: f.delay_up.foot_down_first, split: heldout, mood: imperative, text: "let me get my foot down first before it {arrive.s}"}
      - {id: f.delay_up.subject_feels, split: heldout, text: "{subject} {soft} feels {deg.too} too {delay_early_state.too}"}
      - {id: f.delay_up.cant_keep_up, split: heldout, neg: true, text: "my leg can't keep up with {subject}, it's {deg.too} too {delay_early.too}"}
      - {id: f.delay_up.beat_too_soon, split: heldout, text: "{subject} {arrive.s} {deg.too} too {delay_early.too} in my stride"}
    decrease:  # the push comes too late: it should come earlier
      - {id: f.delay_down.too_late, split: dev, text: "it's {still} {deg.too} too {delay_late.too}"}
      - {id: f.delay_down.arrives_too_late, split: dev, text: "it {still} {arrive.s} {deg.too} too {delay_late.too}"}
      - {id: f.delay_down.after_pushed_off, split: dev, text: "the {push} {soft} {arrive.s} {gait_after}"}
      - {id: f.delay_down.make_it_earlier, split: dev, mood: question, text: "can you make it {arrive.base} {deg.more} {delay_early.more}?"}
      - {id: f.delay_down.not_early_enough, split: dev, neg: true, text: "it's {still} not {deg_enough} {delay_early.enough} enough"}
      - {id: f.delay_down.shouldnt_so_late, split: dev, neg: true, text: "it shouldn't {arrive.base} so {delay_late.too}"}
      - {id: f.delay_down.always_waiting, split: dev, text: "I'm {still} always waiting for it"}
      - {id: f.delay_down.timing_too_late, split: dev, text: "the timing is {still} {deg.too} too {delay_late.too}"}
      - {id: f.delay_down.feels_laggy, split: dev, text: "it {soft} feels {deg.too} too {delay_late_state.too}"}
      - {id: f.delay_down.timing_earlier, split: dev, text: "I'd like the timing {deg.more} {delay_early.more}"}
      - {id: f.delay_down.earlier_please, split: dev, mood: imperative, text: "{deg.more} {delay_early.more}, please"}
      - {id: f.delay_down.doesnt_arrive_early_enough, split: dev, neg: true, text: "it doesn't {arrive.base} {deg_enough} {delay_early.enough} enough"}
      - {id: f.delay_down.by_the_time, split: dev, text: "by the time it {arrive.s} my leg is already moving"}
      - {id: f.delay_down.step_behind, split: dev, text: "it's {still} {soft} a step behind me"}
      - {id: f.delay_down.move_earlier, split: dev, mood: imperative, text: "move the {push} {deg.post} {delay_early.more}"}
      - {id: f.delay_down.can_it_be, split: dev, mood: question, text: "it {arrive.s} {gait_after}, can it be {deg.more} {delay_early.more}?"}
      - {id: f.delay_down.missed_the_moment, split: dev, text: "it {soft} misses the moment I need it"}
      - {id: f.delay_down.never_when_needed, split: dev, neg: true, text: "it never {arrive.s} when I actually need it"}
      - {id: f.delay_down.subject_too_late_for_me, split: dev, text: "{subject} {arrive.s} {deg.too} too {delay_late.too} for me"}
      - {id: f.delay_down.subject_too_slow, split: heldout, text: "the {push} {still} {arrive.s} {deg.too} too {delay_late.too}"}
      - {id: f.delay_down.could_it_sooner, split: heldout, mood: question, text: "could it {arrive.base} {deg.more} {delay_early.more}?"}
      - {id: f.delay_down.halfway, split: heldout, text: "{subject.is} {soft} {arrive.ing} {gait_after}"}
      - {id: f.delay_down.isnt_soon_enough, split: heldout, neg: true, text: "it isn't {arrive.ing} {deg_enough} {delay_early.enough} enough"}
      - {id: f.delay_down.waits_too_long, split: heldout, text: "it {still} waits {deg.too} too long"}
      - {id: f.delay_down.shouldnt_have_to_wait, split: heldout, neg: true, text: "I shouldn't have to wait for it"}
      - {id: f.delay_down.subject_feels_sluggish, split: heldout, text: "{subject} {soft} feels {deg.too} too {delay_late_state.too}"}
      - {id: f.delay_down.bring_forward, split: heldout, mood: imperative, text: "bring the timing forward {deg.post}"}
      - {id: f.delay_down.catch_up, split: heldout, text: "{subject.is} {still} playing catch-up with my leg"}
      - {id: f.delay_down.never_there_in_time, split: heldout, neg: true, text: "{subject.is} never there in time when I need it"}
      - {id: f.delay_down.drags, split: heldout, text: "{subject} {soft} drags behind my stride"}
  both:
    increase:  # stronger and later: too weak and too early
      - {id: f.both_up.weak_and_early, split: dev, text: "it's {deg.too} too {scale_low.too} and it {arrive.s} too {delay_early.too}"}
      - {id: f.both_up.stronger_and_later, split: dev, mood: imperative, text: "{deg.more} {scale_high.more} and {delay_late.more}, please"}
      - {id: f.both_up.make_it_and_have_it, split: dev, mood: question, text: "can you make it {scale_high.more} and have it {arrive.base} {delay_late.more}?"}
      - {id: f.both_up.not_enough_and_before, split: dev, neg: true, text: "it's not {scale_high.enough} enough and it {arrive.s} {gait_before}"}
      - {id: f.both_up.need_more_and_later, split: dev, text: "I need {deg.more} more {push}, and it should {arrive.base} {delay_late.more}"}
      - {id: f.both_up.push_and_timing, split: dev, text: "the {push} is {still} too {scale_low.too}, and the timing's too {delay_early.too}"}
      - {id: f.both_up.not_enough_either, split: dev, neg: true, text: "it's not {deg_enough} {scale_high.enough} enough, and it's not {delay_late.enough} enough either"}
      - {id: f.both_up.as_well, split: heldout, text: "{subject.is} {deg.too} too {scale_low.too}, and it {arrive.s} too {delay_early.too} as well"}
      - {id: f.both_up.verb_and_wait, split: heldout, mood: question, text: "could it {push_verb.base} {scale_high_adv.more} and wait {deg.post} longer before it {arrive.s}?"}
      - {id: f.both_up.not_enough_push_and_before, split: heldout, neg: true, text: "there isn't enough {push}, and it {arrive.s} {gait_before}"}
      - {id: f.both_up.more_and_hold_off, split: heldout, mood: imperative, text: "more {push}, and hold it off {deg.post}"}
    decrease:  # weaker and earlier: too strong and too late
      - {id: f.both_down.strong_and_late, split: dev, text: "it's {deg.too} too {scale_high.too} and it {arrive.s} too {delay_late.too}"}
      - {id: f.both_down.weaker_and_earlier, split: dev, mood: imperative, text: "{deg.more} {scale_low.more} and {delay_early.more}, please"}
      - {id: f.both_down.make_it_and_have_it, split: dev, mood: question, text: "can you make it {scale_low.more} and have it {arrive.base} {delay_early.more}?"}
      - {id: f.both_down.not_gentle_and_after, split: dev, neg: true, text: "it's not {scale_low.enough} enough and it {arrive.s} {gait_after}"}
      - {id: f.both_down.need_less_and_earlier, split: dev, text: "I need {deg.more} less {push}, and it should {arrive.base} {delay_early.more}"}
      - {id: f.both_down.push_and_timing, split: dev, text: "the {push} is {still} too {scale_high.too}, and the timing's too {delay_late.too}"}
      - {id: f.both_down.not_gentle_not_early, split: dev, neg: true, text: "it's not {scale_low.enough} enough, and it doesn't {arrive.base} {delay_early.enough} enough"}
      - {id: f.both_down.as_well, split: heldout, text: "{subject.is} {deg.too} too {scale_high.too}, and it {arrive.s} too {delay_late.too} as well"}
      - {id: f.both_down.verb_and_sooner, split: heldout, mood: question, text: "could it {push_verb.base} {scale_low_adv.more} and {arrive.base} {deg.more} {delay_early.more}?"}
      - {id: f.both_down.shouldnt_and_waiting, split: heldout, neg: true, text: "it shouldn't {push_verb.base} so {scale_high_adv.too}, and I'm waiting on it every step"}
      - {id: f.both_down.ease_off_and_forward, split: heldout, mood: imperative, text: "ease off {deg.post}, and bring it forward"}
  none:
    none:  # vague: no parameter, no direction
      - {id: f.vague.just_off, split: dev, text: "it {still} {soft} just feels off"}
      - {id: f.vague.weird_cant_tell, split: dev, neg: true, text: "something about it is weird, I can't tell what"}
      - {id: f.vague.not_quite_right, split: dev, neg: true, text: "I don't know, it's {still} not quite right"}
      - {id: f.vague.strange, split: dev, text: "it {soft} feels strange"}
      - {id: f.vague.awkward, split: dev, text: "it's {still} {soft} awkward"}
      - {id: f.vague.finger_on_it, split: dev, neg: true, text: "something's not right but I can't put my finger on it"}
      - {id: f.vague.funny_on_hip, split: dev, text: "it feels funny on my hip"}
      - {id: f.vague.hard_to_describe, split: dev, text: "it's hard to describe, it's just odd"}
      - {id: f.vague.not_natural, split: dev, neg: true, text: "it {still} doesn't feel natural"}
      - {id: f.vague.change_something, split: dev, neg: true, mood: question, text: "can you change something? it's not great"}
      - {id: f.vague.not_comfortable, split: dev, neg: true, text: "I'm {still} not comfortable with it"}
      - {id: f.vague.weird_honestly, split: dev, text: "it's a bit weird, honestly"}
      - {id: f.vague.subject_weird_today, split: dev, text: "{subject} {soft} feels weird today"}
      - {id: f.vague.feels_wrong, split: heldout, neg: true, text: "I'm not sure, something feels wrong"}
      - {id: f.vague.throwing_off, split: heldout, text: "it's {still} {soft} throwing me off"}
      - {id: f.vague.clunky, split: heldout, text: "eh, it's {soft} clunky"}
      - {id: f.vague.not_my_walking, split: heldout, neg: true, text: "this doesn't feel like my own walking"}
      - {id: f.vague.uncomfortable_somehow, split: heldout, text: "it's {still} uncomfortable somehow"}
      - {id: f.vague.cant_say_what, split: heldout, neg: true, text: "I can't really say what, but it's wrong"}
      - {id: f.vague.dont_love_it, split: heldout, neg: true, text: "meh, I don't love it"}
      - {id: f.vague.something_up, split: heldout, text: "something is {still} up with it"}
