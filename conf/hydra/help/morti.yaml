# `morti-lab --help`: the config groups and their choices, then the composed config.
app_name: morti-lab
header: |
  morti-lab: closed-loop CPGs for the elastic quadruped Morti, tuned by neuroplastic matching.

  Usage: morti-lab [group=choice ...] [key=value ...]       one run
         morti-lab -m [group=a,b ...] [key=x,y ...]         a sweep (multirun)
  Examples:
    morti-lab                                   the paper's campaign on MuJoCo
    morti-lab task=rollout                      one rollout with params.* (Table S6 optimum)
    morti-lab task=cpg task.duration=10         the CPG alone, no physics
    morti-lab task=plugins                      every registered plugin
footer: |
  Hydra's own options: morti-lab --hydra-help. Full error traces: HYDRA_FULL_ERROR=1.
template: |
  ${hydra.help.header}
  == Config groups (group=choice) ==
  $APP_CONFIG_GROUPS
  == Composed config (override any key with key=value) ==
  $CONFIG

  ${hydra.help.footer}
