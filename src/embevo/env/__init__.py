"""embevo's arena for other learners: a PettingZoo `ParallelEnv` of one arena
(`arena_env.ArenaEnv`) and a Gymnasium-style vector of many (`vector.ArenaVectorEnv`),
both stepping the batch world the experiments use, one control period a step."""
