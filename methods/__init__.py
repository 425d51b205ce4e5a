"""Observer designs, one file per method: each file holds the method's config record (named by
``_target_`` in ``conf/method/NAME.yaml``) and its observer. Nothing here lists them."""
