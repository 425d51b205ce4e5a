# Unconstrained ReLU MLP
name: mlp
hidden: [8, 8]
