"""Pictures: fleet runs (:mod:`.fleet`) and secure zones."""
