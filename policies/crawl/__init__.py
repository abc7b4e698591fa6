"""The thesis controller: virtual equilibrium (Ch. 3), quintic transitions (§3.4), the
static-gait planner and state machine (Ch. 4). Numpy and ``bert_gym.{robot, kinematics,
observation}`` only: importing it loads neither MuJoCo nor the environment."""
