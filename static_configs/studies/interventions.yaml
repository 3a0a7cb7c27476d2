# Issue 30, point 4: what a person's interventions during training and a changing world
# do to learning (docs/PLAN.md, section 4, declared before any arm ran). Each comparison
# sets one arm (its base sweep trained with one schedule) against the base, over the
# same seeds; the primary endpoint of all of them together is one family, Holm-corrected.
#   ism-lab compare --study static_configs/studies/interventions.yaml --root runs/reproduce \
#       --out docs/results/interventions
name: interventions
question: "Does a team that changes, a curriculum, a person's help or a changing office make the policy better or worse?"
primary:                 # the team score per episode with this team, in the layout trained on
  robots: 4
comparisons:
  - name: team
    base: interventions_open
    other: interventions_team
    question: "Does a team that changes while it trains (4, then 6, then 3 robots) do better or worse than a fixed 4?"
  - name: curriculum
    base: interventions_office
    other: interventions_curriculum
    question: "Does a curriculum (the open warehouse to 1.25 M, then the office) beat the office alone at the same budget?"
  - name: help
    base: interventions_office
    other: interventions_help
    question: "Does a person's help early on (items moved to within sight of idle robots to 1.25 M) change what the team learns?"
  - name: doors
    base: interventions_office
    other: interventions_doors
    question: "Does training in a changing office (doors that close and open) make a policy better or worse in the fixed office?"
