# @package _global_
# SMARL with the exact Stackelberg gradient (SPEC 3.3): g = g_p + g_f, i.e. the total
# derivative of Q_i(x, a_L, a_i, a_F(a_i)). Use: smarl-run +experiment=stackelberg_exact
# Measurements behind each setting: docs/market-hierarchies.md (issue 14).
defaults:
  - override /algo: smarl
  - override /schedule: static   # alpha = 1 (conf/schedule/static.yaml): the exact gradient
  - override /algo/exploration: gaussian   # the room-scaled noise below, whatever the preset

algo:
  follower_scale: alpha
  follower_norm: none
  # The primary term at the followers' recomputed (detached) responses, not the buffer's
  # (the thesis's): with g_f and alpha = 1 the update is the exact total derivative (SPEC 3.3).
  primary_followers: response
  lr_final: 0.1   # learning rates decay linearly to 0.1x: the last few percent of accuracy
  # SiLU critics, smooth to every order: the critic's action-gradient, which the exact
  # gradient differentiates, is 5-10x closer to the reward's than an ELU critic's (ELU's
  # curvature jumps at 0) when both are regressed on the chain's exact rewards
  # (81e1ca4:scripts/chain_probe.py critic). The actors stay ELU: SiLU actors too put [0,1,1,1,1]
  # seed 0 at 13.5%. docs/market-hierarchies.md "SiLU critics".
  model:
    critic_activation: silu
    # Critics second order in the joint action (smarl.nets.QuadraticCriticEnsemble): the
    # market's reward is quadratic in the actions, so the critics hold it exactly (partials
    # right to 1e-3 at the end of [0,1,2,3] s1; the bottom firm's argmax straight, curvature
    # 0.02 against 0.1-0.2 for the SiLU MLP). docs/market-hierarchies.md "Quadratic critic head".
    critic_head: quadratic
    # Clipped, not tanh, actor outputs: a follower's best response is affine in its leaders'
    # actions, and with tanh its pre-activation must be atanh of that, bent most near the
    # bounds where the small firms sit (the 4-level chain's firms sat 6-10% off with it).
    # With clip an affine pre-activation is exact. [0,1,2,3] s0 10.4% -> 2.8%,
    # [0,1,1,2,2] s0 5.9% -> 2.9%. docs/market-hierarchies.md "Clipped actor outputs".
    actor_squash: clip
    # Actors affine in their leaders' actions, b(o) + W(o) a_L (smarl.nets.AffineResponse):
    # the argmax class of the quadratic critic above. With an MLP of (o, a_L) the learned
    # responses bent a little along their leaders' explored range, and each leader
    # differentiates that bend: the 4-level chain's leader sat 2-4% high, its bottom firm up to
    # 5.3% low. [0,1,2,3] seed 2: 4.8% -> 0.64% at (120, 12), 5.33% -> 0.54% at (1000, 100);
    # [0,1,1,2,2] seed 1 (120, 12): 2.9% -> 0.57% at half the steps. docs "Affine actor head".
    actor_head: affine
  # A tenth of MADDPG's pre-activation penalty: with 1e-3 an actor stops off its critic's
  # argmax by 2 reg pre / (kappa tanh'(pre)), +2.3% in level and 3% flat in slope for a
  # bottom firm at a = -0.875 (kappa = -4). With peers from the buffer, 1e-4 let followers
  # collapse to q = 0 with peers at their policies none did (docs "Quadratic critic head").
  actor_preact_reg: 1.0e-4
  # Room-scaled exploration: std max(0.3 (1 - |a|), 0.1) at a constant sigma 0.3. A leader in
  # the middle of the box (a = 0: every single leader) varies its commitment 3x as widely as
  # with the default 0.3 -> 0.1, so its followers' response slopes, on which its exact
  # gradient depends through 1 / (1 + sum of slopes) (6x for [0,1,2,2]), are fitted over a
  # wider range; firms near q = 0 keep the default's final 0.1 (the floor: without it a firm
  # that drifts to q = 0 stops exploring there). docs/market-hierarchies.md "Room-scaled exploration".
  exploration:
    std_final: 0.3
    room_floor: 0.1
  # Peers at their current policies in each actor update, not at their stored actions: a
  # follower best-responds to its peers as the level's Nash game defines, not to their
  # exploration noise, which the bound at q = 0 clips one-sidedly (a firm at a = -1 is
  # stored at q = 2.6 on average). This alone, seed 0: [0,1,2,2,2] 67.9% -> 12.3%,
  # [0,1,1,2,2] 36.9% -> 2.0%, [0,1,2,2] 6.6% -> 1.3%; with action_norm_rate below as well
  # 7.9%, 8.9%, 7.1% (docs/market-hierarchies.md "Peers at their current policies").
  peer_actions: policy
  critic:
    # Standardised action inputs: a bottom firm's critic fitted its own action's effect last
    # (dQ/da -0.011 against the true -0.040 at [0,1,2,2,2]'s end; with it -0.010 against
    # -0.017), and its policy sat 6-8% above its best response. Seed 0 against peers alone:
    # [0,1,2,3] 6.4% -> 1.5%, [0,1,1,1,1] 6.4% -> 0.7%, [0,1,2,2,2] 12.3% -> 7.9%, but
    # [0,1,1,2,2] 2.0% -> 8.9% and [0,1,2,2] 1.3% -> 7.1%. docs "Standardised critic actions".
    action_norm_rate: 0.01

# Recent data only (64 rollouts of 64 copies, ~1000 updates). Measured with peers from the
# buffer (before peer_actions=policy): with a buffer holding the whole run a follower
# best-responded to stale peers (stored peer slope -0.19 against the current -0.30,
# followers' slopes 20% too steep, leader +10%). Not re-measured with peers at their policies.
buffer_size: 4096

# Step rule: 20k env steps for two firms, +5k per further firm (each adds a peer or a level
# whose response must settle before its leaders' total derivative is right). Half the rule of
# the MLP actors (40k + 10k): with affine actors [0,1,2,3] s2 is 0.40% at 30k, and
# [0,1,1,2,2] s1 0.57% at 35k (docs "The step rule"). Envs without env.levels count as two firms.
total_steps: ${smarl.steps_for_firms:20000,5000,${oc.select:env.levels,[0,1]}}
