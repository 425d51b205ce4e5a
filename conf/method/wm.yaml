# Wang-Manchester Lipschitz-bounded network (bound: the top-level key gamma)
name: wm
hidden: [8, 8]
