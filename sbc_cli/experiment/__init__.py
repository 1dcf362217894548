"""Experiment sessions: questionnaires, experiment conditions and trials, sample bags.

`questionnaire` imports and scores the post-trial questionnaires; `trials`
picks the experiment rows of a per-approach table, labels their conditions
and summarises them per trial; `synthetic` is the synthetic participant
behind the sample data; `bags` writes trials as ROS 2 bags in one lab's
layout. Nothing here simulates the 3D scene or draws.
"""
