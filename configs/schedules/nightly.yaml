# Nightly evolutions, one per preference: `t2r serve configs/schedules/nightly.yaml` on a Prefect
# server (bash infra/prefect-server.sh; export PREFECT_API_URL=http://127.0.0.1:4200/api).
# Each entry: name (deployment), flow (text_to_robot | evolve | pipeline | compare_preferences |
# curriculum | experiment, or module:flow), cron + timezone, parameters; preset/set resolve the
# flow's `cfg` parameter at registration (re-run `t2r serve` after editing a preset).
schedules:
  - name: nightly-velocity
    flow: pipeline
    cron: "0 2 * * *"
    timezone: UTC
    preset: [quick]
    parameters:
      prompts: [frog]
      workdir: runs/nightly/velocity
      preferences: [velocity]
    tags: [nightly, velocity]

  - name: nightly-energy
    flow: pipeline
    cron: "0 4 * * *"
    timezone: UTC
    preset: [quick]
    parameters:
      prompts: [frog]
      workdir: runs/nightly/energy
      preferences: [energy]
    tags: [nightly, energy]

  - name: weekly-compare
    flow: pipeline
    cron: "0 6 * * sun"
    timezone: UTC
    preset: [quick]
    parameters:
      prompts: [frog, spider]
      workdir: runs/weekly
      preferences: [general, velocity, energy]
    tags: [weekly]
