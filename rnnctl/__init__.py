"""rnnctl: recurrent-neural-network QP control of redundant manipulators."""
