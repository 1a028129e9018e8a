"""A body, from its genome to the batched model the simulators step: ``genome`` (the
representation and its file format) -> ``template`` (what a padded template holds, fitted to
a generation's bodies) -> ``mjcf`` (a genome as MuJoCo XML, alone or in a template) ->
``padded`` (a population compiled and stacked into one ``mjx.Model``). ``_mjx`` imports
``mujoco.mjx`` quietly."""
