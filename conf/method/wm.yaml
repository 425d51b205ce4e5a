# Wang-Manchester Lipschitz-bounded network (bound: the top-level key gamma)
defaults:
  - /schema/method/wm@_here_
  - _self_

name: wm
hidden: [8, 8]
