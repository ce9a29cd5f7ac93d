# base/base: nothing searched (a sweep over it is refused: the space would be empty).
name: none
hyperparameters: false
reward: fixed  # search | random | fixed
