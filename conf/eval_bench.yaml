# Evaluation-harness throughput (pipelines/stages/eval_bench.py).
task: null            # null = the first 3-demo BC task (conf/shared.yaml bc_tasks)
protocol: frozen      # the policy's protocol (conf/shared.yaml bc_grid.protocols)
demos: 3
method: robogpt_2to18 # the policy whose inference is timed
env_seed: 0
first_placement: 10
lockstep: 10          # episodes stepped together, as stage bc_eval
max_steps: 100        # steps per episode in the timed runs
bare_steps: 300       # steps of the bare render + step loop
grid_jobs: 4          # jobs (of `lockstep` episodes) of the 1-worker vs N-worker comparison
workers: 2
