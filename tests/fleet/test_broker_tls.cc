// A broker that requires TLS and a username/password (issue 17, security):
// the test's own mosquitto (tests/fleet/mqtt_fixture.py start-tls: a CA and
// the broker's certificate made with openssl in its temporary folder,
// cafile/certfile/keyfile, require_certificate false, password_file).
// circle_diag's publisher (`history publish`, the same Publisher and disk
// queue) and the collector reach it by mqtts:// with credentials from a file
// or the environment; a wrong password, a missing CA or plain TCP is
// refused with one line, exit 2, nothing stored.
#define BOOST_TEST_MODULE broker_tls
#include <map>

#include "fleet_helpers.h"

using namespace fleet_test;

namespace {

struct TlsBroker {
  std::string state_file = "tls_broker.env";
  std::map<std::string, std::string> state;
  TlsBroker() {
    const std::string cmd = std::string("/usr/bin/python3 ") + MQTT_FIXTURE + " start-tls " + state_file + " > /dev/null";
    BOOST_REQUIRE_MESSAGE(std::system(cmd.c_str()) == 0, cmd);
    std::istringstream lines(slurp(state_file));
    for (std::string line; std::getline(lines, line);)
      if (line.find('=') != std::string::npos) state[line.substr(0, line.find('='))] = line.substr(line.find('=') + 1);
  }
  ~TlsBroker() {
    std::system((std::string("/usr/bin/python3 ") + MQTT_FIXTURE + " stop " + state_file + " > /dev/null").c_str());
  }
};

std::string value_in(const std::string& credentials, const std::string& key) {
  std::istringstream lines(slurp(credentials));
  for (std::string line; std::getline(lines, line);)
    if (line.rfind(key + "=", 0) == 0) return line.substr(key.size() + 1);
  return "";
}

std::size_t stored(const std::string& dir, const std::string& db) {
  Outcome o = run_circdiag("history list --db " + db + " --json", dir);
  BOOST_REQUIRE_MESSAGE(o.exit_code == 0, o.err);
  return json_of(o.out).find("results")->items.size();
}

}  // namespace

BOOST_AUTO_TEST_CASE(publisher_and_collector_reach_a_tls_broker_with_a_password_and_nothing_else_does) {
  TlsBroker broker;
  const std::string dir = fresh_dir("broker_tls");
  const std::string url = broker.state["URL"], credentials = broker.state["CREDENTIALS"];
  BOOST_REQUIRE(url.rfind("mqtts://", 0) == 0);
  const std::string db = "sqlite://" + dir + "/history.db";
  std::string files;
  for (int d = 0; d < 3; ++d) {
    write_text(dir + "/r" + std::to_string(d) + ".json", simulated_result(4 + d, 30 + d, "mill-tls", day_iso(d)));
    files += " " + dir + "/r" + std::to_string(d) + ".json";
  }
  ::setenv("CIRCDIAG_MQTT_CA_FILE", broker.state["CA_FILE"].c_str(), 1);
  // The collector's credentials from the environment; its persistent session made first.
  ::setenv("CIRCDIAG_MQTT_USERNAME", value_in(credentials, "username").c_str(), 1);
  ::setenv("CIRCDIAG_MQTT_PASSWORD", value_in(credentials, "password").c_str(), 1);
  const std::string collect = "history collect --mqtt " + url + " --db " + db + " --client-id tls-collector";
  Outcome session = run_circdiag(collect + " --idle-exit 0.5", dir);
  BOOST_REQUIRE_MESSAGE(session.exit_code == 0, session.err);
  // The publisher's from a file (mode 600).
  Outcome sent = run_circdiag("history publish" + files + " --mqtt " + url + " --credentials " + credentials +
                                  " --queue " + dir + "/queue --wait 10 --confirm-wait 0",  // no collector yet
                              dir);
  BOOST_REQUIRE_MESSAGE(sent.exit_code == 0, sent.err);
  Outcome got = run_circdiag(collect + " --max-messages 3 --idle-exit 10", dir);
  BOOST_REQUIRE_MESSAGE(got.exit_code == 0, got.err);
  BOOST_TEST(stored(dir, db) == 3u);

  // A wrong password: the collector stops at once (no retry fixes it), one line, the password not echoed.
  ::setenv("CIRCDIAG_MQTT_PASSWORD", "not-the-password", 1);
  Outcome denied = run_circdiag(collect + " --idle-exit 10", dir);
  BOOST_TEST(denied.exit_code == 2);
  BOOST_TEST(one_line(denied.err), denied.err);
  BOOST_TEST(denied.err.find("not authorized") != std::string::npos, denied.err);
  BOOST_TEST(denied.err.find("not-the-password") == std::string::npos);
  // The publisher: the result stays queued (circle_diag's gate never waits), publish says so.
  write_text(dir + "/wrong.cred", "username=circdiag\npassword=not-the-password\n");
  BOOST_REQUIRE(std::system(("chmod 600 " + dir + "/wrong.cred").c_str()) == 0);
  auto refused = [&](const std::string& how, const std::string& mqtt_url, const std::string& cred,
                     const std::string& queue) {
    BOOST_TEST_CONTEXT(how) {
      Outcome o = run_circdiag("history publish " + dir + "/r0.json --mqtt " + mqtt_url + " --credentials " + cred +
                                   " --queue " + dir + "/" + queue + " --wait 1",
                               dir);
      BOOST_TEST(o.exit_code == 2);
      BOOST_TEST(one_line(o.err), o.err);
      BOOST_TEST(o.err.find("1 results still queued") != std::string::npos, o.err);
    }
  };
  refused("wrong password", url, dir + "/wrong.cred", "q-password");
  // Plain TCP to the TLS listener.
  refused("no TLS", "tcp://127.0.0.1:" + broker.state["PORT"], credentials, "q-plain");
  // TLS without the broker's CA: its certificate is not trusted.
  ::unsetenv("CIRCDIAG_MQTT_CA_FILE");
  refused("unknown CA", url, credentials, "q-ca");
  BOOST_TEST(stored(dir, db) == 3u);  // nothing more stored
}
