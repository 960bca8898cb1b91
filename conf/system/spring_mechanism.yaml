# placeholder replaced by the systems work
name: spring_mechanism
