# @package logger
backend: none            # no logger; the run directory files are written anyway
