"""The suite's Hydra configs (``config.yaml`` and one folder per config group), shipped with the
package so that an installed kkl-bench finds them (``bench.registry.CONF_DIR``)."""
