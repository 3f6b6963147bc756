<?xml version="1.0" encoding="UTF-8"?>
<!-- The Kotlin binding of the Rust phone core (JNA over its C ABI, include/rendezvous_phone_core.h).
     mvn test needs the library built first (cargo build with the feature "ffi", in phone_core/) and the
     repository's Python environment for the vehicle the test talks to. Paths: -Drendezvous.native.dir=DIR
     (where librendezvous_phone_core.so is), -Drendezvous.python=PYTHON, -Drendezvous.repo=REPO. -->
<project xmlns="http://maven.apache.org/POM/4.0.0" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
         xsi:schemaLocation="http://maven.apache.org/POM/4.0.0 https://maven.apache.org/xsd/maven-4.0.0.xsd">
  <modelVersion>4.0.0</modelVersion>
  <groupId>rendezvous</groupId>
  <artifactId>rendezvous-phone-core-kotlin</artifactId>
  <version>0.1.0</version>
  <packaging>jar</packaging>

  <properties>
    <project.build.sourceEncoding>UTF-8</project.build.sourceEncoding>
    <kotlin.version>2.1.0</kotlin.version>
    <kotlin.compiler.jvmTarget>17</kotlin.compiler.jvmTarget>
    <rendezvous.repo>${project.basedir}/../..</rendezvous.repo>
    <rendezvous.python>${rendezvous.repo}/.venv/bin/python</rendezvous.python>
    <rendezvous.native.dir>${rendezvous.repo}/phone_core/target/debug</rendezvous.native.dir>
  </properties>

  <dependencies>
    <dependency>
      <groupId>org.jetbrains.kotlin</groupId>
      <artifactId>kotlin-stdlib</artifactId>
      <version>${kotlin.version}</version>
    </dependency>
    <dependency>
      <groupId>net.java.dev.jna</groupId>
      <artifactId>jna</artifactId>
      <version>5.15.0</version>
    </dependency>
    <dependency>
      <groupId>org.junit.jupiter</groupId>
      <artifactId>junit-jupiter</artifactId>
      <version>5.11.3</version>
      <scope>test</scope>
    </dependency>
  </dependencies>

  <build>
    <sourceDirectory>src/main/kotlin</sourceDirectory>
    <testSourceDirectory>src/test/kotlin</testSourceDirectory>
    <plugins>
      <plugin>
        <groupId>org.jetbrains.kotlin</groupId>
        <artifactId>kotlin-maven-plugin</artifactId>
        <version>${kotlin.version}</version>
        <executions>
          <execution>
            <id>compile</id>
            <goals><goal>compile</goal></goals>
          </execution>
          <execution>
            <id>test-compile</id>
            <goals><goal>test-compile</goal></goals>
          </execution>
        </executions>
      </plugin>
      <plugin>
        <groupId>org.apache.maven.plugins</groupId>
        <artifactId>maven-surefire-plugin</artifactId>
        <version>3.5.2</version>
        <configuration>
          <systemPropertyVariables>
            <jna.library.path>${rendezvous.native.dir}</jna.library.path>
            <rendezvous.python>${rendezvous.python}</rendezvous.python>
            <rendezvous.repo>${rendezvous.repo}</rendezvous.repo>
          </systemPropertyVariables>
        </configuration>
      </plugin>
    </plugins>
  </build>
</project>
