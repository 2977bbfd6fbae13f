"""SynthLoop-v0: the paper's MDP as a closed loop over the synthetic world.

VideoDrive-v0 plays a recorded drive: when the agent steers, the view does not follow. SynthLoop-v0 plays the
world the synthetic clips are rendered from (:mod:`videodrive.envs.synth`) and renders its ground truth from
wherever the agent has steered the camera, so its observation, reward and ending follow the agent's own drive.

* :mod:`~videodrive.envs.loop.config`: its dict of documented defaults (:data:`DEFAULT_CONFIG`) and their rules;
* :mod:`~videodrive.envs.loop.pose`: the maths of the agent's pose (pixels of the motion formula to metres
  across the road, the lanes the ego car occupies), as pure functions;
* :mod:`~videodrive.envs.loop.scene`: the world of one scenario, its recorded states and the ground truth of
  any pose (:class:`View`: what an observation, the reward and the ending read);
* :mod:`~videodrive.envs.loop.env`: the gymnasium env, registered as ``videodrive/SynthLoop-v0``.

See ``docs/design.md#closed-loop``.
"""
