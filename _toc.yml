# Table of contents. Every page of the book is listed here (only_build_toc_files).
# Chapter N of the book (and its exercises N.k, its questions ch<N>.*) is the
# N-th notebook of book/ below, in this order.
format: jb-book
root: book/intro
parts:
  - caption: Planning with a model
    chapters:
      - file: book/mdp_dynamic_programming
  - caption: Learning from experience
    chapters:
      - file: book/monte_carlo
      - file: book/td_learning
      - file: book/q_learning
      - file: book/sarsa_vs_q_learning
  - caption: Function approximation
    chapters:
      - file: book/linear_regression
      - file: book/feature_q_learning
      - file: book/pendulum_swing_up
  - caption: Deep reinforcement learning
    chapters:
      - file: book/neural_networks
      - file: book/dqn
  - caption: Case study
    chapters:
      - file: book/walker_case_study
  # Last, as in the source documents (the Righetti lecture after its optimal control, the Tseng
  # lecture in an appendix); here they also keep the numbers of chapters 1-11 and their exercises.
  - caption: Policy search
    chapters:
      - file: book/trajectory_optimisation
      - file: book/policy_gradient
  # The student notebooks, as they are (with their stored outputs); never exercises/source.
  - caption: Homework
    chapters:
      - file: book/homework
      - file: exercises/hw2_mdp
      - file: exercises/hw3_rl
      - file: exercises/walker_project
  - caption: Reference
    chapters:
      - file: book/glossary
      - file: book/references
