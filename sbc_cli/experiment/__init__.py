"""Experiment sessions: questionnaires, experiment conditions and trials, sample bags.

`questionnaire` imports and scores the post-trial questionnaires; `analysis`
picks the experiment rows of a per-approach table, labels their conditions
and summarises them per trial; `synthetic` is the synthetic participant
behind the sample data, a human-input source for the sweep's engine that
takes its plan, draws, estimates and trial rules from the live protocol
(`sbc_cli.teleop.protocol`, `sbc_cli.sim.calibration`); `bags` writes trials
as ROS 2 bags in one lab's layout. Nothing here simulates the 3D scene,
draws a design or ends an approach.
"""
