# The paper's training (Sec. IV): SGD at learning rate 1e-3, no schedule, 300 epochs (the
# record's default). The paper does not give the batch size: the record's 64 is this suite's choice.
optimizer: sgd
lr: 0.001
schedule: none
